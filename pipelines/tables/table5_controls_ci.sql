-- title: Table 5 with intervals (sstg's addition). Single-destination SR of each backend × FoV lane, with the Wilson 95 % interval of each.
-- protocol: paper (success within 1.0 m of a goal viewpoint); k = 1
-- needs: outcomes, variants
-- The cells of Table 5 as SR [lo, hi], so a control lane's difference can be read against its sampling error
-- (a minival lane has 30 episodes; `pipelines/controls-full.toml` runs 1,000 a lane).
WITH s AS (
  SELECT coalesce(v.detector_backend, '?') AS backend, v.fov_deg, v.lane, v.representation,
         sum(CAST(o.success AS BIGINT)) AS hits, count(*) AS n
  FROM outcomes o JOIN variants v ON o.variant = v.variant
  WHERE v.protocol = 'paper' AND v.study = 'single' AND o.k = 1 AND v.distance = 'geodesic'
  GROUP BY 1, 2, 3, 4
),
cell AS (SELECT backend, fov_deg, lane, representation, n,
                CAST(round(CAST(hits AS DOUBLE) / n, 3) AS VARCHAR) || ' [' ||
                CAST(round(wilson_lo(hits, n), 3) AS VARCHAR) || ', ' ||
                CAST(round(wilson_hi(hits, n), 3) AS VARCHAR) || ']' AS txt FROM s)
SELECT backend AS "Backend", fov_deg AS "FoV", lane AS "Lane", max(n) AS "Episodes",
       max(CASE WHEN representation = 'camera_node' THEN txt END) AS "Camera node SR [95% CI]",
       max(CASE WHEN representation = 'raw' THEN txt END) AS "Raw RGB-D SR [95% CI]",
       max(CASE WHEN representation = 'fused' THEN txt END) AS "Soft fusion SR [95% CI]"
FROM cell GROUP BY backend, fov_deg, lane ORDER BY lane = 'main' DESC, backend, fov_deg, lane
