-- title: Table S10. Autonomous arrival verification: S@k and SPL@k execute at most k candidates and stop at the first accepted one; P/R compare verifier decisions with the official success test over attempted visits.
-- protocol: paper (success within 1.0 m of a goal viewpoint); autonomous (the verifier decides when to stop)
-- needs: outcomes, variants
WITH o AS (
  SELECT v.representation, v.separation_m, v.decision_rule, o.k, o.success, o.spl, o.attempts,
         o.true_accepts, o.false_accepts, o.false_rejects
  FROM outcomes o JOIN variants v ON o.variant = v.variant
  WHERE v.study = 'verification' AND v.protocol = 'paper'
)
SELECT representation || ', ' || CAST(separation_m AS VARCHAR) || ' m' AS "Candidates", decision_rule AS "Decision rule",
       round(avg(CASE WHEN k = 1 THEN CAST(success AS DOUBLE) END), 3) AS "S@1",
       round(avg(CASE WHEN k = 2 THEN CAST(success AS DOUBLE) END), 3) AS "S@2",
       round(avg(CASE WHEN k = 3 THEN CAST(success AS DOUBLE) END), 3) AS "S@3",
       round(avg(CASE WHEN k = 1 THEN spl END), 3) AS "SPL@1",
       round(avg(CASE WHEN k = 2 THEN spl END), 3) AS "SPL@2",
       round(avg(CASE WHEN k = 3 THEN spl END), 3) AS "SPL@3",
       round(sum(CASE WHEN k = 3 THEN true_accepts END) * 1.0
             / greatest(1, sum(CASE WHEN k = 3 THEN true_accepts + false_accepts END)), 3) AS "P",
       round(sum(CASE WHEN k = 3 THEN true_accepts END) * 1.0
             / greatest(1, sum(CASE WHEN k = 3 THEN true_accepts + false_rejects END)), 3) AS "R",
       round(avg(CASE WHEN k = 3 THEN CAST(attempts AS DOUBLE) END), 3) AS "Attempts"
FROM o
GROUP BY representation, separation_m, decision_rule
ORDER BY representation DESC, separation_m DESC, decision_rule DESC
