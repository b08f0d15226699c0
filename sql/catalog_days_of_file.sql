-- The days on which a file version landed rows.
select distinct date from file_days where sha256 = $sha256 and date is not null order by date
