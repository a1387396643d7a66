-- Each attempt writes its results under its own prefix (jobs/<id>/results/<attempt>); the
-- finishing attempt records its prefix here, so a reader only ever sees the results of the
-- attempt that won. NULL on rows finished before this column: their results are in
-- jobs/<id>/results.
ALTER TABLE jobs ADD COLUMN results_prefix TEXT;
