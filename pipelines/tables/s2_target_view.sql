-- title: Table S2. Target-view coverage: SR with its Wilson 95% interval, SPL with a 10,000-resample bootstrap interval (seed 0, episodes in key order), and failure counts.
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); k = 1
-- needs: outcomes, variants
SELECT v.description AS "Variant",
       round(avg(CAST(o.success AS DOUBLE)), 3) AS "SR",
       '[' || CAST(round(wilson_lo(sum(CAST(o.success AS BIGINT)), count(*)), 3) AS VARCHAR) || ',' ||
              CAST(round(wilson_hi(sum(CAST(o.success AS BIGINT)), count(*)), 3) AS VARCHAR) || ']' AS "SR 95% CI",
       round(avg(o.spl), 3) AS "SPL",
       '[' || CAST(round(bootstrap_lo(o.spl, 0, 10000, o.episode_key), 3) AS VARCHAR) || ',' ||
              CAST(round(bootstrap_hi(o.spl, 0, 10000, o.episode_key), 3) AS VARCHAR) || ']' AS "SPL 95% CI",
       CAST(sum(CASE WHEN o.failure = 'wrong_semantic_candidate' THEN 1 ELSE 0 END) AS VARCHAR) || ' wrong, ' ||
       CAST(sum(CASE WHEN o.failure = 'no_semantic_candidate' THEN 1 ELSE 0 END) AS VARCHAR) || ' missing' AS "Failures"
FROM outcomes o JOIN variants v ON o.variant = v.variant
WHERE v.protocol = 'paper' AND v.study = 'coverage' AND o.k = 1
GROUP BY v.variant, v.description ORDER BY v.variant
