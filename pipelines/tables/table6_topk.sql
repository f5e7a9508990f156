-- title: Table 6. Sequential recovery: fused-only draws all visits from H^F; fusion-aware draws one primary from H^F and 2 m-separated backups from H^R. ΔSR is against the single fused target.
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); oracle feedback after each visit
-- needs: outcomes, variants
WITH rows AS (
  SELECT 1 AS o, 'Single fused target (no recovery)' AS policy, 1 AS k, v.variant FROM variants v
   WHERE v.protocol = 'paper' AND v.lane = 'main' AND v.study = 'single' AND v.fusion AND v.distance = 'geodesic'
  UNION ALL SELECT 2, 'Fusion-aware primary only', 1, v.variant FROM variants v
   WHERE v.protocol = 'paper' AND v.study = 'topk' AND v.representation = 'fusion_aware' AND v.separation_m = 2.0
  UNION ALL SELECT 3, 'Fused-only Top-3 control', 3, v.variant FROM variants v
   WHERE v.protocol = 'paper' AND v.study = 'topk' AND v.representation = 'fused' AND v.k_max = 3 AND v.separation_m = 2.0
  UNION ALL SELECT 4, 'Primary + one diverse residual', 2, v.variant FROM variants v
   WHERE v.protocol = 'paper' AND v.study = 'topk' AND v.representation = 'fusion_aware' AND v.separation_m = 2.0
  UNION ALL SELECT 5, 'Primary + two diverse residuals', 3, v.variant FROM variants v
   WHERE v.protocol = 'paper' AND v.study = 'topk' AND v.representation = 'fusion_aware' AND v.separation_m = 2.0
),
scored AS (
  SELECT r.o, r.policy, r.k, avg(CAST(o.success AS DOUBLE)) AS sr, avg(o.spl) AS spl, sum(CAST(o.success AS BIGINT)) AS successes
  FROM rows r JOIN outcomes o ON o.variant = r.variant AND o.k = r.k
  GROUP BY r.o, r.policy, r.k
)
SELECT s.policy AS "Candidate policy", s.k AS "K", round(s.sr, 3) AS "SR",
       CASE WHEN s.o = 1 THEN NULL ELSE round(s.sr - b.sr, 3) END AS "ΔSR",
       round(s.spl, 3) AS "SPL", s.successes AS "Successes"
FROM scored s CROSS JOIN (SELECT sr FROM scored WHERE o = 1) b
ORDER BY s.o
