-- The greatest run id (run ids sort by start time).
select max(run_id) from runs
