"""Forecasting for the floor: spatial grouping (10 -> 100 robots), controls from plans, the Forecaster facade, the
served MLflow pyfunc."""
