-- title: Table S11. Corruption grid on the target-view oracle map: mean SR over seeds; each three-column group is false-positive probability 0/0.05/0.15.
-- protocol: paper (success within 1.0 m of a goal viewpoint); nearest labelled node, k = 1
-- needs: outcomes, variants
WITH runs AS (
  SELECT v.keep_probability AS keep, v.semantic_dropout AS d, v.false_positive AS fp, v.corruption_seed AS seed,
         avg(CAST(o.success AS DOUBLE)) AS sr
  FROM outcomes o JOIN variants v ON o.variant = v.variant
  WHERE v.study = 'corruption' AND v.protocol = 'paper' AND o.k = 1
  GROUP BY 1, 2, 3, 4
),
m AS (SELECT keep, d, fp, avg(sr) AS sr FROM runs GROUP BY keep, d, fp)
SELECT keep AS "Nodes",
  round(max(CASE WHEN d = 0 AND fp = 0 THEN sr END), 3) AS "D0 FP0",
  round(max(CASE WHEN d = 0 AND fp = 0.05 THEN sr END), 3) AS "D0 FP0.05",
  round(max(CASE WHEN d = 0 AND fp = 0.15 THEN sr END), 3) AS "D0 FP0.15",
  round(max(CASE WHEN d = 0.1 AND fp = 0 THEN sr END), 3) AS "D0.1 FP0",
  round(max(CASE WHEN d = 0.1 AND fp = 0.05 THEN sr END), 3) AS "D0.1 FP0.05",
  round(max(CASE WHEN d = 0.1 AND fp = 0.15 THEN sr END), 3) AS "D0.1 FP0.15",
  round(max(CASE WHEN d = 0.25 AND fp = 0 THEN sr END), 3) AS "D0.25 FP0",
  round(max(CASE WHEN d = 0.25 AND fp = 0.05 THEN sr END), 3) AS "D0.25 FP0.05",
  round(max(CASE WHEN d = 0.25 AND fp = 0.15 THEN sr END), 3) AS "D0.25 FP0.15",
  round(max(CASE WHEN d = 0.5 AND fp = 0 THEN sr END), 3) AS "D0.5 FP0",
  round(max(CASE WHEN d = 0.5 AND fp = 0.05 THEN sr END), 3) AS "D0.5 FP0.05",
  round(max(CASE WHEN d = 0.5 AND fp = 0.15 THEN sr END), 3) AS "D0.5 FP0.15"
FROM m GROUP BY keep ORDER BY keep DESC
