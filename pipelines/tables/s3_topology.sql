-- title: Table S3. Independent topology construction: nodes and edges per scene and in all.
-- protocol: topology only (no success measure)
-- needs: nodes, edges
WITH n AS (SELECT scene_id, count(*) AS nodes FROM nodes GROUP BY scene_id),
     e AS (SELECT scene_id, count(*) AS edges FROM edges GROUP BY scene_id),
     per AS (SELECT n.scene_id, n.nodes, coalesce(e.edges, 0) AS edges FROM n LEFT JOIN e ON n.scene_id = e.scene_id)
SELECT "Split / scene", "Nodes", "Edges" FROM (
  SELECT 0 AS o, 'All scenes (' || CAST(count(*) AS VARCHAR) || ')' AS "Split / scene", sum(nodes) AS "Nodes", sum(edges) AS "Edges" FROM per
  UNION ALL
  SELECT 1 AS o, scene_id, nodes, edges FROM per
) ORDER BY o, "Split / scene"
