-- title: Table 4. Cumulative component ablation on the same episodes, topology and detector responses. SR/SPL after at most K destinations; DTG for one-shot variants.
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); oracle feedback for K > 1
-- needs: outcomes, variants
-- Each row adds one factor: metric depth, then fusion, then residual recovery (K = 3, 2 m apart).
WITH rows AS (
  SELECT CASE WHEN NOT v.depth THEN 1 WHEN NOT v.fusion THEN 2 WHEN v.recovery = 'none' THEN 3 ELSE 4 END AS o,
         CASE WHEN v.depth THEN '✓' ELSE '✗' END AS depth, CASE WHEN v.fusion THEN '✓' ELSE '✗' END AS fusion,
         CASE WHEN v.recovery = 'residual' THEN '✓' ELSE '✗' END AS recovery, v.k_max AS k, v.variant
  FROM variants v
  WHERE v.protocol = 'paper' AND v.lane = 'main' AND v.distance = 'geodesic' AND v.decision_rule IS NULL
    AND (v.study = 'single' OR (v.study = 'topk' AND v.recovery = 'residual' AND v.k_max = 3 AND v.separation_m = 2.0))
),
named AS (
  SELECT r.*, CASE r.o WHEN 1 THEN 'Camera-node baseline' WHEN 2 THEN '+ metric grounding'
                       WHEN 3 THEN '+ source-aware fusion' ELSE '+ residual recovery' END AS name
  FROM rows r
)
SELECT r.name AS "Variant", r.depth AS "Depth", r.fusion AS "Fusion", r.recovery AS "Recovery", r.k AS "K",
       round(avg(CAST(o.success AS DOUBLE)), 3) AS "SR", round(avg(o.spl), 3) AS "SPL",
       CASE WHEN r.k = 1 THEN round(avg(o.dtg_m), 3) END AS "DTG"
FROM named r JOIN outcomes o ON o.variant = r.variant AND o.k = r.k
GROUP BY r.o, r.name, r.depth, r.fusion, r.recovery, r.k
ORDER BY r.o
