//! A stage with its parameters as JSON ([`AnyStage`]): what a registry lists, what the pipeline's DAG holds and
//! what `sstg stage NAME` and the other commands run. [`entry`] makes one from a typed [`Stage`].

use std::marker::PhantomData;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::{Error, Result};
use crate::stage::{Ctx, Input, Kind, Port, Report, Stage};

/// A stage with its parameters as JSON.
pub trait AnyStage: Sync {
    /// [`Stage::NAME`].
    fn name(&self) -> &'static str;
    /// [`Stage::VERSION`].
    fn version(&self) -> u32;
    /// [`Stage::ABOUT`].
    fn about(&self) -> &'static str;
    /// [`Stage::OUTPUTS`].
    fn outputs(&self) -> &'static [Port];
    /// [`Stage::NAV`].
    fn nav(&self) -> bool;
    /// [`Stage::EVALUATOR`].
    fn evaluator(&self) -> bool;
    /// [`Stage::KIND`].
    fn kind(&self) -> Kind;
    /// The default parameters.
    fn defaults(&self) -> Value;
    /// `base` (default: the defaults) with `settings` applied, checked against the typed parameters.
    ///
    /// # Errors
    /// An unknown key or a value of the wrong type, with the valid keys.
    fn configure(&self, base: Option<&Value>, settings: &[(String, String)]) -> Result<Value>;
    /// What it reads with `params`.
    ///
    /// # Errors
    /// When the parameters do not parse or name a backend that does not exist.
    fn inputs(&self, params: &Value) -> Result<Vec<Input>>;
    /// Runs it.
    ///
    /// # Errors
    /// [`Error::Stage`] with the stage's own error, or a parameter error.
    fn run(&self, params: &Value, ctx: &Ctx<'_>) -> Result<Report>;
}

/// [`AnyStage`] of the typed stage `S`, for a registry's list: `&entry::<Fuse>()`.
pub const fn entry<S: Stage>() -> Entry<S> {
    Entry(PhantomData)
}

/// [`AnyStage`] of a typed [`Stage`] (made by [`entry`]).
pub struct Entry<S>(PhantomData<fn() -> S>);

/// `params` as `S`'s typed parameters.
///
/// # Errors
/// [`Error::BadInput`] when they do not parse.
pub fn typed<S: Stage>(params: &Value) -> Result<S::Params> {
    S::Params::deserialize(params).map_err(|e| Error::BadInput(format!("{} parameters: {e}", S::NAME)))
}

/// A stage's parameters as JSON (what its cache key holds).
///
/// # Errors
/// [`Error::BadInput`] when a number is not finite (JSON has no NaN or infinity), [`Error::Internal`] when they
/// do not serialise (a parameter struct sstg defines badly).
pub fn to_json<P: Serialize + serde::de::DeserializeOwned + PartialEq>(stage: &str, params: &P) -> Result<Value> {
    let v = serde_json::to_value(params)
        .map_err(|e| Error::Internal(format!("{stage} parameters do not serialise: {e}")))?;
    // JSON has no NaN or infinity (serde_json writes them as null), so two different parameter sets would share
    // a cache key: a value that does not come back as it went in is refused.
    if P::deserialize(&v).ok().as_ref() != Some(params) {
        return Err(Error::BadInput(format!(
            "{stage} parameters: a number is not finite (NaN or infinity); every parameter must be a finite number"
        )));
    }
    Ok(v)
}

impl<S: Stage> AnyStage for Entry<S> {
    fn name(&self) -> &'static str {
        S::NAME
    }
    fn version(&self) -> u32 {
        S::VERSION
    }
    fn about(&self) -> &'static str {
        S::ABOUT
    }
    fn outputs(&self) -> &'static [Port] {
        S::OUTPUTS
    }
    fn nav(&self) -> bool {
        S::NAV
    }
    fn evaluator(&self) -> bool {
        S::EVALUATOR
    }
    fn kind(&self) -> Kind {
        S::KIND
    }
    fn defaults(&self) -> Value {
        to_json(S::NAME, &S::Params::default()).unwrap_or(Value::Null)
    }
    fn configure(&self, base: Option<&Value>, settings: &[(String, String)]) -> Result<Value> {
        let base = match base {
            Some(v) => typed::<S>(v)?,
            None => S::Params::default(),
        };
        let p = crate::params::apply(S::NAME, &base, settings)?;
        S::check(&p).map_err(|e| Error::Stage(Box::new(e)))?;
        to_json(S::NAME, &p)
    }
    fn inputs(&self, params: &Value) -> Result<Vec<Input>> {
        S::inputs(&typed::<S>(params)?).map_err(|e| Error::Stage(Box::new(e)))
    }
    fn run(&self, params: &Value, ctx: &Ctx<'_>) -> Result<Report> {
        S::run(&typed::<S>(params)?, ctx).map_err(|e| Error::Stage(Box::new(e)))
    }
}
