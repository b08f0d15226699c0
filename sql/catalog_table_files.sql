-- Catalog: every source file version seen (path + content hash), with its row accounting:
-- rows_in = rows_kept + rows_duplicate + rows_quarantined.
create table if not exists files (
    path varchar not null,
    sha256 varchar not null,
    size_bytes bigint not null,
    status varchar not null,          -- landed | ingested | quarantined | duplicate | superseded
    reason varchar,                   -- why quarantined / duplicate of which file / what superseded it
    warnings varchar,
    rows_in bigint not null default 0,
    rows_kept bigint not null default 0,
    rows_duplicate bigint not null default 0,
    rows_quarantined bigint not null default 0,
    first_ts timestamptz,
    last_ts timestamptz,
    run_id varchar not null,
    ingested_at timestamptz not null,
    primary key (path, sha256)
)
