-- title: Table 5. Same-response RGB-D and fusion ablations across backend and FoV: each entry is SR/SPL for one destination.
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); k = 1
-- needs: outcomes, variants
WITH s AS (
  SELECT coalesce(v.detector_backend, '?') AS backend, v.fov_deg, v.representation,
         avg(CAST(o.success AS DOUBLE)) AS sr, avg(o.spl) AS spl, count(*) AS n
  FROM outcomes o JOIN variants v ON o.variant = v.variant
  WHERE v.protocol = 'paper' AND v.study = 'single' AND o.k = 1 AND v.representation IN ('camera_node', 'raw', 'fused')
    AND v.variant NOT LIKE '%graph%'
  GROUP BY 1, 2, 3
),
cell AS (SELECT backend, fov_deg, representation, n,
                CAST(round(sr, 3) AS VARCHAR) || '/' || CAST(round(spl, 3) AS VARCHAR) AS txt FROM s)
SELECT backend AS "Backend", fov_deg AS "FoV", max(n) AS "Episodes",
       max(CASE WHEN representation = 'camera_node' THEN txt END) AS "Camera node",
       max(CASE WHEN representation = 'raw' THEN txt END) AS "Raw RGB-D",
       max(CASE WHEN representation = 'fused' THEN txt END) AS "Soft fusion"
FROM cell GROUP BY backend, fov_deg ORDER BY backend, fov_deg
