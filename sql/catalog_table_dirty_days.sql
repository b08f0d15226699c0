-- Catalog: days whose set of landed fragments changed and that must be (re-)published.
create table if not exists dirty_days (
    date date primary key
)
