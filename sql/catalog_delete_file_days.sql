-- Forget a file version's per-day accounting (it was superseded).
delete from file_days where sha256 = $sha256
