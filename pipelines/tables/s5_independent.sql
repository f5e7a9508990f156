-- title: Table S5. Independent-topology results: SR intervals are Wilson; SPL intervals use 10,000 episode-level bootstrap resamples (seed 0).
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); k = 1
-- needs: outcomes, variants
WITH rows AS (
  SELECT v.variant, coalesce(v.detector_backend, 'Oracle') AS backend,
         CASE v.representation WHEN 'independent_oracle' THEN 'evaluator geometry' WHEN 'camera_node' THEN 'camera node'
              WHEN 'raw' THEN 'raw RGB-D' ELSE 'soft fusion' END AS representation,
         CASE WHEN v.fov_deg IS NULL THEN '–' ELSE CAST(v.fov_deg AS VARCHAR) || '°' END AS sensor,
         CASE v.representation WHEN 'independent_oracle' THEN 0 WHEN 'camera_node' THEN 1 WHEN 'raw' THEN 2 ELSE 3 END AS o
  FROM variants v
  WHERE v.protocol = 'paper' AND v.lane = 'main'  -- the main lane; Table 5 shows the controls
    AND (v.study = 'oracle' OR (v.study = 'single' AND v.distance = 'geodesic'))
)
SELECT r.backend AS "Backend", r.representation AS "Representation", r.sensor AS "Sensor",
       round(avg(CAST(o.success AS DOUBLE)), 3) AS "SR",
       '[' || CAST(round(wilson_lo(sum(CAST(o.success AS BIGINT)), count(*)), 3) AS VARCHAR) || ',' ||
              CAST(round(wilson_hi(sum(CAST(o.success AS BIGINT)), count(*)), 3) AS VARCHAR) || ']' AS "SR 95% CI",
       round(avg(o.spl), 3) AS "SPL",
       '[' || CAST(round(bootstrap_lo(o.spl, 0, 10000, o.episode_key), 3) AS VARCHAR) || ',' ||
              CAST(round(bootstrap_hi(o.spl, 0, 10000, o.episode_key), 3) AS VARCHAR) || ']' AS "SPL 95% CI",
       round(avg(o.dtg_m), 3) AS "DTG"
FROM rows r JOIN outcomes o ON o.variant = r.variant AND o.k = 1
GROUP BY r.o, r.backend, r.representation, r.sensor ORDER BY r.o, r.backend
