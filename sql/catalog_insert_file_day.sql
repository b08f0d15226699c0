-- Record the rows a file version landed on one day (null: its undated rows); counts come at publish.
insert into file_days (sha256, date, rows_in, rows_kept, rows_duplicate, rows_quarantined)
values ($sha256, $date, $rows_in, $rows_kept, $rows_duplicate, $rows_quarantined)
