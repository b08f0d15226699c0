-- Content hashes of the live file versions that landed rows on day $day.
select distinct d.sha256
from file_days d join files f on f.sha256 = d.sha256
where d.date = $day and f.status in ('landed', 'ingested')
order by d.sha256
