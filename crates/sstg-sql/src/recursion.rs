//! A bound on recursive CTEs. DataFusion 56 runs `WITH RECURSIVE` until an iteration adds no row and has no
//! limit of its own, so a recursion without an end runs until memory or time is gone. [`cap`] puts a
//! [`RowCap`] above every `RecursiveQueryExec` of a physical plan: the recursion's rows and batches (each
//! iteration gives at least one) are counted as they come, and the statement fails with an error that names the
//! limit once either passes it.

use std::sync::Arc;

use datafusion::common::tree_node::{Transformed, TreeNode, TreeNodeRecursion};
use datafusion::error::{DataFusionError, Result};
use datafusion::execution::{SendableRecordBatchStream, TaskContext};
use datafusion::physical_expr::PhysicalExpr;
use datafusion::physical_plan::recursive_query::RecursiveQueryExec;
use datafusion::physical_plan::stream::RecordBatchStreamAdapter;
use datafusion::physical_plan::{DisplayAs, DisplayFormatType, ExecutionPlan, PlanProperties};
use futures::StreamExt as _;

/// The most rows one recursive CTE may produce, all iterations together. The paper's queries use none; a walk
/// over a run's topology (a few thousand edges per scene) stays far below it.
pub const MAX_RECURSIVE_ROWS: usize = 1_000_000;

/// The most batches one recursive CTE may produce: each iteration gives at least one, so this bounds the
/// iterations (a walk over a scene's topology takes a few hundred; each iteration re-runs the recursive term).
pub const MAX_RECURSIVE_BATCHES: usize = 10_000;

/// `plan` with a [`RowCap`] of `max_rows` above each recursive CTE.
pub fn cap(plan: Arc<dyn ExecutionPlan>, max_rows: usize) -> Result<Arc<dyn ExecutionPlan>> {
    plan.transform_up(|node| {
        if node.downcast_ref::<RecursiveQueryExec>().is_some() {
            Ok(Transformed::yes(Arc::new(RowCap { input: node, max_rows }) as Arc<dyn ExecutionPlan>))
        } else {
            Ok(Transformed::no(node))
        }
    })
    .map(|t| t.data)
}

/// Passes its input's batches on and fails once more than `max_rows` rows have passed.
#[derive(Debug)]
pub struct RowCap {
    input: Arc<dyn ExecutionPlan>,
    max_rows: usize,
}

impl DisplayAs for RowCap {
    fn fmt_as(&self, _: DisplayFormatType, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "RowCap: max_rows={}", self.max_rows)
    }
}

impl ExecutionPlan for RowCap {
    fn name(&self) -> &'static str {
        "RowCap"
    }

    fn properties(&self) -> &Arc<PlanProperties> {
        self.input.properties()
    }

    fn children(&self) -> Vec<&Arc<dyn ExecutionPlan>> {
        vec![&self.input]
    }

    fn apply_expressions(
        &self,
        _: &mut dyn FnMut(&Arc<dyn PhysicalExpr>) -> Result<TreeNodeRecursion>,
    ) -> Result<TreeNodeRecursion> {
        Ok(TreeNodeRecursion::Continue)
    }

    fn with_new_children(self: Arc<Self>, mut children: Vec<Arc<dyn ExecutionPlan>>) -> Result<Arc<dyn ExecutionPlan>> {
        match children.pop() {
            Some(input) if children.is_empty() => Ok(Arc::new(RowCap { input, max_rows: self.max_rows })),
            _ => Err(DataFusionError::Internal("RowCap has exactly one child".into())),
        }
    }

    fn execute(&self, partition: usize, context: Arc<TaskContext>) -> Result<SendableRecordBatchStream> {
        let max = self.max_rows;
        let (mut rows, mut batches) = (0usize, 0usize);
        let stream = self.input.execute(partition, context)?.map(move |batch| {
            let batch = batch?;
            rows += batch.num_rows();
            batches += 1;
            if rows > max || batches > MAX_RECURSIVE_BATCHES {
                let (n, what) = if rows > max { (max, "rows") } else { (MAX_RECURSIVE_BATCHES, "iterations") };
                return Err(DataFusionError::ResourcesExhausted(format!(
                    "a recursive CTE passed {n} {what} (sstg sql's limit on WITH RECURSIVE: {max} rows, \
                     {MAX_RECURSIVE_BATCHES} iterations): its recursive term never stops adding rows, or the walk \
                     is larger than a run's tables explain; add a stopping condition (WHERE depth < N)"
                )));
            }
            Ok(batch)
        });
        Ok(Box::pin(RecordBatchStreamAdapter::new(self.input.schema(), stream)))
    }
}
