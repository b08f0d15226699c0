-- A day no longer has rows (its only file was replaced).
delete from partitions where date = $date
