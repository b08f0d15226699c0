-- Catalog: the published day partitions of the poses table (and its day quarantine).
create table if not exists partitions (
    date date primary key,
    rows bigint not null,
    robots bigint not null,
    rows_quarantined bigint not null,
    rows_duplicate bigint not null,
    bytes bigint not null,
    content_sha256 varchar not null,   -- SHA-256 of the published part-0.parquet
    files bigint not null,             -- source files that contributed rows
    run_id varchar not null,
    published_at timestamptz not null
)
