-- An older version of a path is replaced by new content: it stops contributing rows.
update files set status = 'superseded', reason = $reason
where path = $path and sha256 = $sha256
