//! Flat copies of a module's parameters (in visiting order, with their
//! burn parameter ids so optimizer state still matches after a reload).

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::tensor::{Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// One parameter tensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SavedParam {
    /// burn parameter id (optimizer state is keyed by it).
    pub id: u64,
    /// Tensor shape.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub data: Vec<f32>,
}

struct Collect {
    params: Vec<SavedParam>,
}

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val();
        let shape = t.dims().to_vec();
        let data = t.into_data().try_to_vec::<f32>().unwrap_or_default();
        self.params.push(SavedParam {
            id: param.id.val(),
            shape,
            data,
        });
    }
}

/// All float parameters of `module`, in visiting order.
pub fn collect<M: Module>(module: &M) -> Vec<SavedParam> {
    let mut c = Collect { params: Vec::new() };
    module.visit(&mut c);
    c.params
}

struct Load<'a> {
    params: std::slice::Iter<'a, SavedParam>,
    error: Option<String>,
}

impl ModuleMapper for Load<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let Some(saved) = self.params.next() else {
            self.error
                .get_or_insert_with(|| "fewer saved parameters than the model has".into());
            return param;
        };
        let current = param.val();
        let dims = current.dims();
        if saved.shape != dims.as_slice() || saved.data.len() != dims.iter().product::<usize>() {
            self.error.get_or_insert_with(|| {
                format!(
                    "parameter shape {:?} saved, model has {:?}",
                    saved.shape, dims
                )
            });
            return param;
        }
        let device = current.device();
        let t = Tensor::<D>::from_data(TensorData::new(saved.data.clone(), dims), &device);
        let mut p = Param::from_tensor(t);
        p.id = ParamId::from(saved.id);
        p
    }
}

/// `module` with its parameters replaced by `params` (same architecture);
/// errors name the first mismatch.
pub fn load<M: Module>(module: M, params: &[SavedParam]) -> Result<M, String> {
    let mut l = Load {
        params: params.iter(),
        error: None,
    };
    let m = module.map(&mut l);
    if l.params.next().is_some() {
        l.error
            .get_or_insert_with(|| "more saved parameters than the model has".into());
    }
    match l.error {
        Some(e) => Err(e),
        None => Ok(m),
    }
}

/// Values of one parameter tensor as a flat vector.
pub fn values<const D: usize>(param: &Param<Tensor<D>>) -> Vec<f32> {
    param
        .val()
        .into_data()
        .try_to_vec::<f32>()
        .unwrap_or_default()
}
