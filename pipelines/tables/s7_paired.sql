-- title: Table S7. Paired changes: gains/losses count success discordances from the first variant to the second; p is the exact McNemar test; ΔSPL with a paired bootstrap 95% interval (10,000 resamples, seed 20260719).
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); k = 1, episodes joined on key
-- needs: outcomes, variants
WITH roles AS (
  SELECT v.variant, v.k_max AS k,
         CASE WHEN v.study = 'single' AND NOT v.depth THEN 'camera'
              WHEN v.study = 'single' AND NOT v.fusion THEN 'raw'
              WHEN v.study = 'single' THEN 'fused'
              WHEN v.recovery = 'same_layer' AND v.fusion THEN 'fused_top3'
              WHEN v.recovery = 'residual' THEN 'aware_top3' END AS role
  FROM variants v
  WHERE v.protocol = 'paper' AND v.lane = 'main' AND v.distance = 'geodesic' AND v.decision_rule IS NULL
    AND (v.study = 'single' OR (v.study = 'topk' AND v.k_max = 3 AND v.separation_m = 2.0))
),
pairs AS (
  SELECT 1 AS o, 'camera → raw' AS name, 'camera' AS a, 'raw' AS b
  UNION ALL SELECT 2, 'raw → fused', 'raw', 'fused'
  UNION ALL SELECT 3, 'camera → fused', 'camera', 'fused'
  UNION ALL SELECT 4, 'fused Top-3 → fusion-aware Top-3', 'fused_top3', 'aware_top3'
),
joined AS (
  SELECT p.o, p.name, x.episode_key, CAST(x.success AS BIGINT) AS sa, CAST(y.success AS BIGINT) AS sb, x.spl AS spla, y.spl AS splb
  FROM pairs p
  JOIN roles ra ON ra.role = p.a JOIN roles rb ON rb.role = p.b
  JOIN outcomes x ON x.variant = ra.variant AND x.k = ra.k
  JOIN outcomes y ON y.variant = rb.variant AND y.k = x.k AND y.episode_key = x.episode_key
)
SELECT name AS "Comparison",
       CAST(sum(CASE WHEN sa = 0 AND sb = 1 THEN 1 ELSE 0 END) AS VARCHAR) || '/' ||
       CAST(sum(CASE WHEN sa = 1 AND sb = 0 THEN 1 ELSE 0 END) AS VARCHAR) AS "Gain/loss",
       mcnemar_p(sum(CASE WHEN sa = 0 AND sb = 1 THEN 1 ELSE 0 END), sum(CASE WHEN sa = 1 AND sb = 0 THEN 1 ELSE 0 END)) AS "p",
       round(avg(splb - spla), 3) AS "ΔSPL",
       '[' || CAST(round(paired_bootstrap_lo(spla, splb, 20260719, 10000, episode_key), 3) AS VARCHAR) || ',' ||
              CAST(round(paired_bootstrap_hi(spla, splb, 20260719, 10000, episode_key), 3) AS VARCHAR) || ']' AS "95% CI"
FROM joined GROUP BY o, name ORDER BY o
