-- title: Table M1. Map maintenance on the changed house (W2's episodes): the stale map (survey 1 alone), maps updated by folding in a re-survey of a fraction of survey 1's places, and a fresh map (survey 2 alone). SR intervals are Wilson, SPL intervals 10,000 episode-level bootstrap resamples (seed 0); views and detector requests are what each map cost beyond survey 1; on the episodes whose category had an object moved, SR and the exact McNemar p (gains/losses) against the stale and the fresh map.
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); after at most K destinations (oracle feedback for K > 1); DTG for one-shot variants
-- needs: outcomes, variants, map_costs, object_changes
WITH lanes AS (
  SELECT c.position, c.lane, c.resurvey, c.views_new, c.requests_new, v.variant, v.k_max AS k,
         split_part(v.variant, '/', 2) AS policy
  FROM map_costs c JOIN variants v ON v.lane = c.lane
  WHERE v.protocol = 'paper'
),
moved AS (SELECT DISTINCT scene_id, category FROM object_changes WHERE change = 'moved'),
o AS (
  SELECT l.position, l.lane, l.policy, l.k, x.episode_key, CAST(x.success AS BIGINT) AS s, x.spl, x.dtg_m,
         m.scene_id IS NOT NULL AS moved
  FROM lanes l JOIN outcomes x ON x.variant = l.variant AND x.k = l.k
  LEFT JOIN moved m ON m.scene_id = x.scene_id AND m.category = x.category
),
vs AS (
  SELECT a.lane, a.policy,
         sum(CASE WHEN a.moved THEN a.s ELSE 0 END) AS moved_successes,
         sum(CASE WHEN a.moved THEN 1 ELSE 0 END) AS moved_episodes,
         sum(CASE WHEN a.moved AND a.s = 1 AND st.s = 0 THEN 1 ELSE 0 END) AS gain_stale,
         sum(CASE WHEN a.moved AND a.s = 0 AND st.s = 1 THEN 1 ELSE 0 END) AS loss_stale,
         sum(CASE WHEN a.moved AND a.s = 1 AND fr.s = 0 THEN 1 ELSE 0 END) AS gain_fresh,
         sum(CASE WHEN a.moved AND a.s = 0 AND fr.s = 1 THEN 1 ELSE 0 END) AS loss_fresh
  FROM o a
  JOIN o st ON st.lane = 'stale' AND st.policy = a.policy AND st.episode_key = a.episode_key
  JOIN o fr ON fr.lane = 'fresh' AND fr.policy = a.policy AND fr.episode_key = a.episode_key
  GROUP BY a.lane, a.policy
),
scores AS (
  SELECT position, lane, policy, avg(CAST(s AS DOUBLE)) AS sr, wilson_lo(sum(s), count(*)) AS sr_lo,
         wilson_hi(sum(s), count(*)) AS sr_hi, avg(spl) AS spl, bootstrap_lo(spl, 0, 10000, episode_key) AS spl_lo,
         bootstrap_hi(spl, 0, 10000, episode_key) AS spl_hi, CASE WHEN k = 1 THEN avg(dtg_m) END AS dtg, k
  FROM o GROUP BY position, lane, policy, k
)
SELECT CASE WHEN sc.lane = 'stale' THEN 'stale (survey 1)' WHEN sc.lane = 'fresh' THEN 'fresh (survey 2 alone)'
            ELSE 'updated (survey 1 + ' || CAST(l.resurvey AS VARCHAR) || ' re-survey)' END AS "Map",
       sc.policy AS "Variant", sc.k AS "K",
       l.views_new AS "Views",
       l.requests_new AS "Requests",
       round(sc.sr, 3) AS "SR",
       '[' || CAST(round(sc.sr_lo, 3) AS VARCHAR) || ',' || CAST(round(sc.sr_hi, 3) AS VARCHAR) || ']' AS "SR 95% CI",
       round(sc.spl, 3) AS "SPL",
       '[' || CAST(round(sc.spl_lo, 3) AS VARCHAR) || ',' || CAST(round(sc.spl_hi, 3) AS VARCHAR) || ']' AS "SPL 95% CI",
       round(sc.dtg, 3) AS "DTG",
       CAST(round(CAST(v.moved_successes AS DOUBLE) / CAST(v.moved_episodes AS DOUBLE), 3) AS VARCHAR) || ' (' ||
         CAST(v.moved_episodes AS VARCHAR) || ')' AS "SR moved (n)",
       CASE WHEN sc.lane <> 'stale' THEN CAST(v.gain_stale AS VARCHAR) || '/' || CAST(v.loss_stale AS VARCHAR) END
         AS "vs stale: gain/loss",
       CASE WHEN sc.lane <> 'stale' THEN mcnemar_p(v.gain_stale, v.loss_stale) END AS "p (stale)",
       CASE WHEN sc.lane <> 'fresh' THEN CAST(v.gain_fresh AS VARCHAR) || '/' || CAST(v.loss_fresh AS VARCHAR) END
         AS "vs fresh: gain/loss",
       CASE WHEN sc.lane <> 'fresh' THEN mcnemar_p(v.gain_fresh, v.loss_fresh) END AS "p (fresh)"
FROM scores sc
JOIN (SELECT DISTINCT position, lane, resurvey, views_new, requests_new FROM lanes) l ON l.lane = sc.lane
JOIN vs v ON v.lane = sc.lane AND v.policy = sc.policy
ORDER BY sc.position, sc.policy
