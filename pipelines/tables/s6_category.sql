-- title: Table S6. Per-category audit: SR/SPL per category over the same episodes, for the camera-node, raw RGB-D and fused maps.
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); k = 1
-- needs: outcomes, variants
WITH s AS (
  SELECT o.category, v.representation, count(*) AS n,
         CAST(round(avg(CAST(o.success AS DOUBLE)), 3) AS VARCHAR) || '/' || CAST(round(avg(o.spl), 3) AS VARCHAR) AS txt
  FROM outcomes o JOIN variants v ON o.variant = v.variant
  WHERE o.k = 1 AND v.protocol = 'paper' AND v.lane = 'main'
    AND (v.study = 'coverage' OR (v.study = 'single' AND v.distance = 'geodesic'))
  GROUP BY o.category, v.representation
)
SELECT category || ' (' || CAST(max(n) AS VARCHAR) || ')' AS "Category (n)",
       max(CASE WHEN representation = 'target_view' THEN txt END) AS "Target-view oracle",
       max(CASE WHEN representation = 'camera_node' THEN txt END) AS "Camera node",
       max(CASE WHEN representation = 'raw' THEN txt END) AS "Raw RGB-D",
       max(CASE WHEN representation = 'fused' THEN txt END) AS "Soft fusion"
FROM s GROUP BY category ORDER BY category
