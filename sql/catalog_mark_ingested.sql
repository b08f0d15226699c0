-- A landed file becomes ingested once none of its days waits to be published.
update files set status = 'ingested'
where status = 'landed'
  and sha256 not in (select d.sha256 from file_days d join dirty_days x on x.date = d.date)
