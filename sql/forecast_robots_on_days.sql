-- The robots with raw poses on the days $d0 .. $d1.
select distinct robot_id
from poses
where date between $d0 and $d1
order by robot_id
