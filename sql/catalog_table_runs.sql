-- Catalog: one row per ingest run.
create table if not exists runs (
    run_id varchar primary key,
    started_at timestamptz not null,
    finished_at timestamptz,
    source varchar not null,
    range_start date,
    range_end date,
    status varchar not null,          -- running | succeeded | failed
    message varchar,
    files_seen bigint,
    files_new bigint,
    days_published bigint,
    rows_in bigint,
    rows_kept bigint,
    rows_quarantined bigint
)
