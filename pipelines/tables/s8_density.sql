-- title: Table S8. Independent topology density ceiling: nested farthest-point prefixes of the topology with evaluator labels.
-- protocol: paper (success within 1.0 m of a goal viewpoint; SPL = S·ℓ/max(ℓ, p)); nearest labelled node, k = 1
-- needs: outcomes, variants, nodes
WITH per_scene AS (SELECT scene_id, count(*) AS n FROM nodes GROUP BY scene_id),
fr AS (SELECT v.variant, v.density_fraction AS f FROM variants v WHERE v.study = 'density' AND v.protocol = 'paper'),
sizes AS (SELECT fr.variant, sum(greatest(1, CAST(ceil(per_scene.n * fr.f) AS BIGINT))) AS nodes FROM fr CROSS JOIN per_scene GROUP BY fr.variant)
SELECT fr.f AS "Node fraction", s.nodes AS "Nodes", round(avg(CAST(o.success AS DOUBLE)), 3) AS "SR",
       round(avg(o.spl), 3) AS "SPL", round(avg(o.dtg_m), 3) AS "DTG"
FROM fr JOIN sizes s ON s.variant = fr.variant JOIN outcomes o ON o.variant = fr.variant AND o.k = 1
GROUP BY fr.f, s.nodes ORDER BY fr.f
