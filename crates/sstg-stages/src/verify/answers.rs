//! The per-candidate verification cache: one answer per candidate signature, kept across runs.
//!
//! The verify stage re-runs whenever its visits change (a re-fusion moves some STOP poses), but most of the
//! candidates it looks at are the same ones as before. [`CachedVerifier`] answers those from a side cache
//! (`sstg_core::store`, `CACHE/verify-answers/<hh>/<key>.json`) keyed by the verifier key and the candidate's
//! signature; the verifier key hashes the backend, its parameters and the digest of what it looks at (the world,
//! or the recorded answers). Only candidates
//! whose signature (scene, category, STOP and object to 10 µm, source view and box) is new are verified. An
//! answer is stored reduced to the one depth the decision rules read ([`verify::measured`]), so a cached answer
//! gives the same verdict bytes as a fresh one (tested by the pipeline's cache test).

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::{Deserialize, Serialize};
use sstg_core::store::Store;

use crate::verify::{self, Depth, Request, Response, Verifier};

/// The directory of the stage cache that keeps the answers.
pub const DIR: &str = "verify-answers";

/// Bumped whenever a kept answer could stand for another verification.
/// 3: the depth kept as its bits (a JSON number read back can be an ulp off, and tables must be the same bytes
/// from a kept answer as from a fresh one).
const SALT: &str = "sstg verify answers 3";

/// A stored answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Stored {
    signature: String,
    status: sstg_tables::responses::Status,
    raw: Option<String>,
    /// The measured depth's `f64` bits.
    depth_bits: Option<u64>,
}

/// A verifier that asks `inner` only about candidates it has not seen.
pub struct CachedVerifier<'a> {
    inner: &'a dyn Verifier,
    store: Store,
    verifier: String,
    hits: AtomicUsize,
    misses: AtomicUsize,
}

impl<'a> CachedVerifier<'a> {
    /// Answers of the verifier named by `verifier` (a digest of what decides its answers), kept under `root`.
    pub fn new(inner: &'a dyn Verifier, root: &Path, verifier: &str) -> Self {
        Self {
            inner,
            store: Store::new(root, DIR, SALT, "json"),
            verifier: verifier.to_owned(),
            hits: AtomicUsize::new(0),
            misses: AtomicUsize::new(0),
        }
    }

    /// Candidates answered from the cache.
    pub fn hits(&self) -> usize {
        self.hits.load(Ordering::Relaxed)
    }

    /// Candidates the inner verifier was asked about.
    pub fn misses(&self) -> usize {
        self.misses.load(Ordering::Relaxed)
    }

    fn key(&self, signature: &str) -> String {
        self.store.key(&[self.verifier.as_str(), signature])
    }

    fn load(&self, request: &Request) -> Option<Response> {
        let bytes = self.store.get(&self.key(&request.signature))?;
        // A damaged or foreign file is not an answer: ask again (and overwrite it).
        let s: Stored = serde_json::from_slice(&bytes).ok()?;
        (s.signature == request.signature).then_some(Response {
            status: s.status,
            raw: s.raw,
            depth: Depth::Measured(s.depth_bits.map(f64::from_bits)),
        })
    }
}

impl Verifier for CachedVerifier<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }

    fn verify(&self, request: &Request) -> crate::Result<Response> {
        if let Some(r) = self.load(request) {
            self.hits.fetch_add(1, Ordering::Relaxed);
            return Ok(r);
        }
        self.misses.fetch_add(1, Ordering::Relaxed);
        let fresh = verify::measured(&self.inner.verify(request)?, &request.category);
        let Depth::Measured(depth_m) = fresh.depth else {
            return Ok(fresh);
        };
        let stored = Stored {
            signature: request.signature.clone(),
            status: fresh.status,
            raw: fresh.raw.clone(),
            depth_bits: depth_m.map(f64::to_bits),
        };
        // The cache is an optimisation: an answer that cannot be stored is still returned.
        if let Ok(text) = serde_json::to_string(&stored) {
            let _ = self.store.put(&self.key(&request.signature), text.as_bytes());
        }
        Ok(fresh)
    }
}
