-- title: Table S4. Detector requests and candidate generation: requests, completed responses, parsed detections, valid depth candidates, retained fused candidates.
-- protocol: counts (no success measure)
-- needs: responses, detections, candidates, clusters
WITH r AS (SELECT backend, count(*) AS requests, sum(CASE WHEN status = 'ok' THEN 1 ELSE 0 END) AS completed
           FROM responses GROUP BY backend),
     d AS (SELECT backend, sum(CASE WHEN status = 'ok' THEN 1 ELSE 0 END) AS raw_detections FROM detections GROUP BY backend),
     c AS (SELECT backend, sum(CASE WHEN status = 'ok' THEN 1 ELSE 0 END) AS valid_depth FROM candidates GROUP BY backend),
     f AS (SELECT count(*) AS fused FROM clusters WHERE retained)
SELECT r.backend AS "Backend", r.requests AS "Requests", r.completed AS "Completed",
       coalesce(d.raw_detections, 0) AS "Raw detections", coalesce(c.valid_depth, 0) AS "Valid depth candidates",
       f.fused AS "Fused candidates"
FROM r LEFT JOIN d ON r.backend = d.backend LEFT JOIN c ON r.backend = c.backend CROSS JOIN f
ORDER BY r.backend
