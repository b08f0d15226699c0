-- A day's inputs changed: publish it again.
insert into dirty_days (date) values ($date) on conflict do nothing
