-- The rows of a classified day that were not kept, in the quarantine schema's column order.
select
    $day::date as date, action, final_rule as rule,
    case when final_rule = 'conflicting_duplicate' then 'rows with this (robot_id, ts) disagree on x, y, theta, v or omega'
         when final_rule = 'duplicate_exact' then 'exact duplicate of the kept row'
         else detail end as detail,
    source_file, sha256,
    case when final_rule = 'conflicting_duplicate' then $run_id else run_id end as run_id,
    file_row, robot_id, ts, x, y, theta, v, omega, raw
from classified
where action <> 'kept'
order by source_file, file_row
