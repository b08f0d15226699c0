-- Catalog: row accounting of one file version (by content hash) for one UTC day; date is null for
-- the rows that have no usable timestamp (and for a file rejected whole).
create table if not exists file_days (
    sha256 varchar not null,
    date date,
    rows_in bigint not null,
    rows_kept bigint,
    rows_duplicate bigint,
    rows_quarantined bigint
)
