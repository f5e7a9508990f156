-- title: Table 5. Same-response RGB-D and fusion ablations across backend and FoV: each entry is SR/SPL for one destination.
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); k = 1
-- needs: outcomes, variants
-- Each lane (`main`, or a control's name) has a camera-node, a raw and a fused single-target variant.
WITH s AS (
  SELECT coalesce(v.detector_backend, '?') AS backend, v.fov_deg,
         v.lane,
         v.representation,
         avg(CAST(o.success AS DOUBLE)) AS sr, avg(o.spl) AS spl, count(*) AS n
  FROM outcomes o JOIN variants v ON o.variant = v.variant
  WHERE v.protocol = 'paper' AND v.study = 'single' AND o.k = 1 AND v.distance = 'geodesic'
  GROUP BY 1, 2, 3, 4
),
cell AS (SELECT backend, fov_deg, lane, representation, n,
                CAST(round(sr, 3) AS VARCHAR) || '/' || CAST(round(spl, 3) AS VARCHAR) AS txt FROM s)
SELECT backend AS "Backend", fov_deg AS "FoV", lane AS "Lane", max(n) AS "Episodes",
       max(CASE WHEN representation = 'camera_node' THEN txt END) AS "Camera node",
       max(CASE WHEN representation = 'raw' THEN txt END) AS "Raw RGB-D",
       max(CASE WHEN representation = 'fused' THEN txt END) AS "Soft fusion"
FROM cell GROUP BY backend, fov_deg, lane ORDER BY lane = 'main' DESC, backend, fov_deg, lane
