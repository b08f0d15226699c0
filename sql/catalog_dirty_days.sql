-- Days waiting to be (re-)published.
select date from dirty_days order by date
