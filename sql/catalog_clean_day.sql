-- A day has been published: it is no longer dirty.
delete from dirty_days where date = $date
