-- First and last raw pose record of the lake, read from its first and last days only
-- (min/max of ts come from the Parquet statistics: no scan).
select min(ts) as first_ts, max(ts) as last_ts
from poses
where date = $first_day or date = $last_day
