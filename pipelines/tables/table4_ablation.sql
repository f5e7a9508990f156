-- title: Table 4. Cumulative component ablation on the same episodes, topology and detector responses. SR/SPL after at most K destinations; DTG for one-shot variants.
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); oracle feedback for K > 1
-- needs: outcomes, variants
WITH rows AS (
  SELECT 1 AS o, 'Camera-node baseline' AS name, '✗' AS depth, '✗' AS fusion, '✗' AS recovery, 1 AS k, 'camera_node' AS variant
  UNION ALL SELECT 2, '+ metric grounding', '✓', '✗', '✗', 1, 'raw'
  UNION ALL SELECT 3, '+ source-aware fusion', '✓', '✓', '✗', 1, 'fused'
  UNION ALL SELECT 4, '+ residual recovery', '✓', '✓', '✓', 3, 'fusion_aware_top3_sep2'
)
SELECT r.name AS "Variant", r.depth AS "Depth", r.fusion AS "Fusion", r.recovery AS "Recovery", r.k AS "K",
       round(avg(CAST(o.success AS DOUBLE)), 3) AS "SR", round(avg(o.spl), 3) AS "SPL",
       CASE WHEN r.k = 1 THEN round(avg(o.dtg_m), 3) END AS "DTG"
FROM rows r JOIN outcomes o ON o.variant = r.variant AND o.k = r.k
GROUP BY r.o, r.name, r.depth, r.fusion, r.recovery, r.k
ORDER BY r.o
