-- Published days and the SHA-256 of each day's part file.
select date, content_sha256 from partitions order by date
