-- Robots with raw poses in [$t0_us, $t1_us) (epoch microseconds) of the given Parquet files.
select distinct robot_id
from read_parquet($files)
where epoch_us(ts) >= $t0_us and epoch_us(ts) < $t1_us
order by robot_id
