//! The network a policy runs, and the one way decisions come out of it.
//!
//! [`Policy`] is what the VO loops need from a network: logits for an
//! observation and the grid table its grid head indexes; its provided
//! [`Policy::decide`] (argmax per head, [`Action::decisions`]) is the only
//! greedy decision path, shared by the host runner, the RL tooling and the
//! firmware loop. [`FoldedF32`], [`ModelInt8`] and [`ModelInt8View`] (the
//! int8 weights read in place from the blob) implement it, and so does
//! [`LoadedModel`], a decoded blob of either kind as its header says.
//!
//! `LoadedModel` is generic over where the network lives (`Box` on a host,
//! `&'static mut` in a firmware image), so this crate needs no allocator.

use core::ops::{Deref, DerefMut};

use vo_core::Decisions;

use crate::dims::{N_GRID, N_LOGITS};
use crate::folded::{FoldedF32, Scratch};
use crate::int8::{ModelInt8, ModelInt8View};
use crate::model::{ModelF32, Quantisation};
use crate::observation::Observation;
use crate::policy::{Action, Rng};
use crate::Error;

/// A network the VO loops can run.
pub trait Policy {
    /// The network's logits (keyframe head, then grid head), with the
    /// caller's working memory.
    fn logits<const K: usize>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
    ) -> [f32; N_LOGITS];

    /// Grid cell sizes (pixels) of the grid head, in logit order (the blob's
    /// table).
    fn grid_table(&self) -> &[u16; N_GRID];

    /// The greedy action (argmax per head) and the VO decisions it means.
    fn act<const K: usize>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
    ) -> (Action, Decisions) {
        let action = Action::argmax(&self.logits(obs, scratch));
        (action, action.decisions(self.grid_table()))
    }

    /// The greedy VO decisions for `obs`.
    fn decide<const K: usize>(&self, obs: &Observation<K>, scratch: &mut Scratch<K>) -> Decisions {
        self.act(obs, scratch).1
    }

    /// Decisions sampled from each head's softmax with the caller's RNG.
    fn decide_sampled<const K: usize, R: Rng + ?Sized>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
        rng: &mut R,
    ) -> Decisions {
        Action::sample(&self.logits(obs, scratch), rng).decisions(self.grid_table())
    }
}

impl Policy for FoldedF32 {
    fn logits<const K: usize>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
    ) -> [f32; N_LOGITS] {
        FoldedF32::logits(self, obs, scratch)
    }
    fn grid_table(&self) -> &[u16; N_GRID] {
        &self.grid_cell_px
    }
}

impl Policy for ModelInt8 {
    fn logits<const K: usize>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
    ) -> [f32; N_LOGITS] {
        ModelInt8::logits(self, obs, scratch)
    }
    fn grid_table(&self) -> &[u16; N_GRID] {
        &self.header().grid_cell_px
    }
}

impl Policy for ModelInt8View<'_> {
    fn logits<const K: usize>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
    ) -> [f32; N_LOGITS] {
        ModelInt8View::logits(self, obs, scratch)
    }
    fn grid_table(&self) -> &[u16; N_GRID] {
        &self.header().grid_cell_px
    }
}

/// A decoded agent blob: the folded f32 network (from an f32 blob) or the
/// int8 one (from an int8 blob). `F` and `Q` say where each lives.
#[derive(Debug)]
pub enum LoadedModel<F, Q> {
    /// Folded f32 network.
    F32(F),
    /// int8 network.
    Int8(Q),
}

impl<F, Q> LoadedModel<F, Q>
where
    F: DerefMut<Target = FoldedF32>,
    Q: DerefMut<Target = ModelInt8>,
{
    /// Decode `blob` (f32 or int8, from its header) into storage the
    /// closures provide: for an f32 blob `work` (the unfolded model, only
    /// working memory, dropped afterwards) and `f32`, for an int8 blob
    /// `int8`. Errors as [`crate::blob::decode_f32`] /
    /// [`crate::int8::decode_int8`].
    pub fn load<W: DerefMut<Target = ModelF32>>(
        blob: &[u8],
        work: impl FnOnce() -> W,
        f32: impl FnOnce() -> F,
        int8: impl FnOnce() -> Q,
    ) -> Result<Self, Error> {
        Ok(match crate::blob::read_header(blob)?.quantisation {
            Quantisation::F32 => {
                let mut model = work();
                crate::blob::decode_f32(blob, &mut model)?;
                let mut folded = f32();
                folded.fold_from(&model);
                LoadedModel::F32(folded)
            }
            Quantisation::Int8 => {
                let mut model = int8();
                crate::int8::decode_int8(blob, &mut model)?;
                LoadedModel::Int8(model)
            }
        })
    }
}

impl<F, Q> LoadedModel<F, Q>
where
    F: Deref<Target = FoldedF32>,
    Q: Deref<Target = ModelInt8>,
{
    /// The blob's weight storage.
    pub fn quantisation(&self) -> Quantisation {
        match self {
            LoadedModel::F32(_) => Quantisation::F32,
            LoadedModel::Int8(_) => Quantisation::Int8,
        }
    }

    /// "f32" or "int8".
    pub fn kind(&self) -> &'static str {
        match self {
            LoadedModel::F32(_) => "f32",
            LoadedModel::Int8(_) => "int8",
        }
    }

    /// Bytes of the decoded network.
    pub fn bytes(&self) -> usize {
        match self {
            LoadedModel::F32(_) => core::mem::size_of::<FoldedF32>(),
            LoadedModel::Int8(_) => core::mem::size_of::<ModelInt8>(),
        }
    }
}

impl<F, Q> Policy for LoadedModel<F, Q>
where
    F: Deref<Target = FoldedF32>,
    Q: Deref<Target = ModelInt8>,
{
    fn logits<const K: usize>(
        &self,
        obs: &Observation<K>,
        scratch: &mut Scratch<K>,
    ) -> [f32; N_LOGITS] {
        match self {
            LoadedModel::F32(f) => f.deref().logits(obs, scratch),
            LoadedModel::Int8(q) => q.deref().logits(obs, scratch),
        }
    }
    fn grid_table(&self) -> &[u16; N_GRID] {
        match self {
            LoadedModel::F32(f) => Policy::grid_table(f.deref()),
            LoadedModel::Int8(q) => Policy::grid_table(q.deref()),
        }
    }
}
