-- title: Table S9. Sequential candidates and separation sensitivity: a positive separation greedily removes candidates near earlier ones.
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL@k accumulates legs through the first success); oracle feedback after each visit
-- needs: outcomes, variants
SELECT CASE v.representation WHEN 'fusion_aware' THEN 'fusion-aware residual' ELSE v.representation END AS "Map",
       CASE WHEN v.separation_m = 0 THEN 'none' ELSE CAST(v.separation_m AS VARCHAR) || ' m' END AS "Separation",
       round(avg(CASE WHEN o.k = 1 THEN CAST(o.success AS DOUBLE) END), 3) AS "Success@1",
       round(avg(CASE WHEN o.k = 2 THEN CAST(o.success AS DOUBLE) END), 3) AS "Success@2",
       round(avg(CASE WHEN o.k = 3 THEN CAST(o.success AS DOUBLE) END), 3) AS "Success@3",
       round(avg(CASE WHEN o.k = 1 THEN o.spl END), 3) AS "SPL@1",
       round(avg(CASE WHEN o.k = 2 THEN o.spl END), 3) AS "SPL@2",
       round(avg(CASE WHEN o.k = 3 THEN o.spl END), 3) AS "SPL@3"
FROM outcomes o JOIN variants v ON o.variant = v.variant
WHERE v.protocol = 'paper' AND v.study = 'topk'
GROUP BY v.representation, v.separation_m
ORDER BY CASE v.representation WHEN 'raw' THEN 1 WHEN 'fused' THEN 2 ELSE 3 END, v.separation_m
