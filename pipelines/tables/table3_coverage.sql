-- title: Table 3. Coverage–semantics decomposition: target-view maps use goal-derived capture poses; independent maps do not.
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); one destination, k = 1
-- needs: outcomes, variants, nodes, goals
WITH sizes AS (
  SELECT 'target_view' AS representation, count(*) AS nodes
    FROM (SELECT DISTINCT scene_id, category, object_id FROM goals WHERE viewpoint_index IS NOT NULL)
  UNION ALL SELECT 'independent_oracle', count(*) FROM nodes
  UNION ALL SELECT 'fused', count(*) FROM nodes
),
rows AS (
  SELECT v.variant, v.representation,
         CASE WHEN v.representation = 'target_view' THEN 'Target-view' ELSE 'Independent' END AS protocol_name,
         CASE WHEN v.representation = 'fused' THEN coalesce(v.detector_backend, 'detector') || ' fused' ELSE 'Oracle' END AS semantics,
         CASE v.representation WHEN 'target_view' THEN 1 WHEN 'independent_oracle' THEN 2 ELSE 3 END AS o
  FROM variants v
  WHERE v.protocol = 'paper' AND v.lane = 'main'
    AND (v.study IN ('coverage', 'oracle') OR (v.study = 'single' AND v.fusion AND v.distance = 'geodesic'))
)
SELECT r.protocol_name AS "Map protocol", r.semantics AS "Semantics", s.nodes AS "Nodes",
       round(avg(CAST(o.success AS DOUBLE)), 3) AS "SR", round(avg(o.spl), 3) AS "SPL", round(avg(o.dtg_m), 3) AS "DTG"
FROM rows r JOIN outcomes o ON o.variant = r.variant AND o.k = 1 JOIN sizes s ON s.representation = r.representation
GROUP BY r.o, r.protocol_name, r.semantics, s.nodes
ORDER BY r.o
