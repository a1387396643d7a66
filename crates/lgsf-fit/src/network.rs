//! The signed-distance MLP: 3 -> hidden layers (ReLU) -> 1, with the input concatenated
//! (and the concatenation scaled by 1/sqrt 2) before one hidden layer, geometric init, and
//! three hand-derived passes over a batch of points:
//!
//! 1. forward: f(x), keeping the activations (the ReLU masks are `a > 0`);
//! 2. spatial gradient: g = d f / d x by one vector-Jacobian pass from the output down;
//! 3. reverse: given dL/df and dL/dg per point, the weight gradient of both passes. The
//!    masks are constant (a ReLU's second derivative is zero), so reversing the gradient
//!    pass is masked matrix products going up, next to the ordinary backprop going down.
//!
//! Per layer of width h that is six (M x h)(h x h)-sized products, against twelve for
//! three forward-mode tangents. Buffers live in a [`Workspace`] sized once per batch size.

use crate::linalg::{column_sums, for_rows, matmul, Dst, View};
use rand::Rng;
use rand_distr::{Distribution, Normal};

const INV_SQRT2: f32 = std::f32::consts::FRAC_1_SQRT_2;

/// Shape of one linear layer and where its weights (out x in, row-major) and bias live in
/// the flat parameter vector.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Layer {
    inputs: usize,
    outputs: usize,
    weights: usize,
    bias: usize,
}

/// Network shape: `hidden` ReLU layers of `width`, skip before linear layer `skip` (0: none).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Architecture {
    /// Hidden layers.
    pub hidden: usize,
    /// Width of the hidden layers.
    pub width: usize,
    /// Linear layer whose input is `[previous, x] / sqrt 2`; 0 disables the skip.
    pub skip: usize,
}

/// Per linear layer of a network of `arch`, in order: (outputs, inputs) of its weights.
pub fn layer_shapes(arch: Architecture) -> Vec<(usize, usize)> {
    layout(arch).0.iter().map(|l| (l.outputs, l.inputs)).collect()
}

/// The linear layers of `arch` and the length of its flat parameter vector.
fn layout(arch: Architecture) -> (Vec<Layer>, usize) {
    let mut layers = Vec::with_capacity(arch.hidden + 1);
    let mut offset = 0;
    for l in 0..=arch.hidden {
        let inputs = if l == 0 { 3 } else { arch.width };
        let outputs = if l == arch.hidden {
            1
        } else if arch.skip > 0 && l + 1 == arch.skip {
            arch.width - 3
        } else {
            arch.width
        };
        layers.push(Layer { inputs, outputs, weights: offset, bias: offset + inputs * outputs });
        offset += inputs * outputs + outputs;
    }
    (layers, offset)
}

/// The network: its architecture and its flat parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    arch: Architecture,
    layers: Vec<Layer>,
    /// All weights and biases, layer by layer (weights then bias).
    pub params: Vec<f32>,
}

impl Mlp {
    /// A network with the geometric initialisation of SAL / NeuralGF: hidden weights
    /// N(0, sqrt 2 / sqrt out), zero biases, last layer N(-sqrt(pi)/sqrt(in), 1e-4) with bias
    /// `radius` (positive inside).
    pub fn new(arch: Architecture, radius: f32, rng: &mut impl Rng) -> Self {
        let (layers, count) = layout(arch);
        let mut params = vec![0.0f32; count];
        for (l, layer) in layers.iter().enumerate() {
            let (mean, std) = if l == arch.hidden {
                (-(std::f64::consts::PI.sqrt()) / (layer.inputs as f64).sqrt(), 1e-4)
            } else {
                (0.0, 2f64.sqrt() / (layer.outputs as f64).sqrt())
            };
            let normal = Normal::new(mean, std).expect("valid normal");
            for w in &mut params[layer.weights..layer.bias] {
                *w = normal.sample(rng) as f32;
            }
            if l == arch.hidden {
                params[layer.bias] = radius;
            }
        }
        Self { arch, layers, params }
    }

    /// A network of `arch` with the given flat parameters (layer by layer, weights then
    /// bias); `None` when their number does not fit the architecture.
    pub fn from_params(arch: Architecture, params: Vec<f32>) -> Option<Self> {
        let (layers, count) = layout(arch);
        (params.len() == count).then_some(Self { arch, layers, params })
    }

    /// Per linear layer, in order: (outputs, inputs) of its row-major weight matrix.
    pub fn layer_shapes(&self) -> Vec<(usize, usize)> {
        layer_shapes(self.arch)
    }

    /// The weights (outputs x inputs, row-major) and the bias of linear layer `l`.
    pub fn layer_params(&self, l: usize) -> (&[f32], &[f32]) {
        let layer = self.layers[l];
        (&self.params[layer.weights..layer.bias], &self.params[layer.bias..layer.bias + layer.outputs])
    }

    /// The architecture.
    pub fn architecture(&self) -> Architecture {
        self.arch
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// Multiply-accumulates per point of one forward pass (sum of in x out over layers).
    pub fn macs_per_point(&self) -> usize {
        self.layers.iter().map(|l| l.inputs * l.outputs).sum()
    }

    fn weights(&self, l: usize) -> View<'_> {
        let layer = self.layers[l];
        View::new(&self.params[layer.weights..layer.bias], layer.outputs, layer.inputs)
    }

    fn bias(&self, l: usize) -> &[f32] {
        let layer = self.layers[l];
        &self.params[layer.bias..layer.bias + layer.outputs]
    }

    /// Input width of layer `l` that comes from the previous activation (excludes the skip's x).
    fn inner_inputs(&self, l: usize) -> usize {
        if l > 0 && l == self.arch.skip {
            self.layers[l].inputs - 3
        } else {
            self.layers[l].inputs
        }
    }

    /// Forward pass (and, with `with_grad`, the spatial gradient) of the first
    /// `ws.rows` points in `ws.x`; results in `ws.f` and `ws.g`.
    pub fn forward(&self, ws: &mut Workspace, with_grad: bool) {
        let m = ws.rows;
        let hidden = self.arch.hidden;
        for l in 0..hidden {
            let layer = self.layers[l];
            let (before, rest) = ws.acts.split_at_mut(l);
            let out = &mut rest[0][..m * layer.outputs];
            if l > 0 && l == self.arch.skip {
                build_skip_input(&mut ws.skip_input, &before[l - 1], &ws.x, self.layers[l - 1].outputs, m);
            }
            let input = View::new(self.stored_input(l, &ws.x, before, &ws.skip_input, m), m, layer.inputs);
            matmul(Dst::new(out, layer.outputs), input, self.weights(l).t(), 1.0, false);
            let bias = self.bias(l);
            for_rows(out, layer.outputs, |_, row| {
                for (v, b) in row.iter_mut().zip(bias) {
                    *v = (*v + b).max(0.0);
                }
            });
        }
        let last = self.layers[hidden];
        let input = View::new(&ws.acts[hidden - 1][..m * last.inputs], m, last.inputs);
        matmul(Dst::new(&mut ws.f[..m], 1), input, self.weights(hidden).t(), 1.0, false);
        let b = self.bias(hidden)[0];
        ws.f[..m].iter_mut().for_each(|v| *v += b);
        if with_grad {
            self.spatial_gradient(ws);
        }
    }

    /// The input matrix of layer `l` as the forward pass left it: x, the previous
    /// activation, or the skip concatenation.
    fn stored_input<'a>(&self, l: usize, x: &'a [f32], acts: &'a [Vec<f32>], skip_input: &'a [f32], m: usize) -> &'a [f32] {
        let width = self.layers[l].inputs;
        if l == 0 {
            &x[..m * 3]
        } else if l == self.arch.skip {
            &skip_input[..m * width]
        } else {
            &acts[l - 1][..m * width]
        }
    }

    /// d_l = d f / d z_l for every hidden layer, top down, and g = d f / d x.
    fn spatial_gradient(&self, ws: &mut Workspace) {
        let m = ws.rows;
        let hidden = self.arch.hidden;
        let top = hidden - 1;
        let w_last = &self.params[self.layers[hidden].weights..self.layers[hidden].bias];
        let acts = &ws.acts;
        for_rows(&mut ws.dgrad[top][..m * w_last.len()], w_last.len(), |i, row| {
            let a = &acts[top][i * w_last.len()..(i + 1) * w_last.len()];
            for ((d, &w), &av) in row.iter_mut().zip(w_last).zip(a) {
                *d = if av > 0.0 { w } else { 0.0 };
            }
        });
        for l in (1..hidden).rev() {
            let (lower, upper) = ws.dgrad.split_at_mut(l);
            let layer = self.layers[l];
            let inner = self.inner_inputs(l);
            let scale = if l == self.arch.skip { INV_SQRT2 } else { 1.0 };
            let dst = &mut lower[l - 1][..m * inner];
            let d_l = View::new(&upper[0][..m * layer.outputs], m, layer.outputs);
            matmul(Dst::new(dst, inner), d_l, self.weights(l).cols(0, inner), scale, false);
            mask_inactive(dst, &acts[l - 1], inner);
        }
        let g = &mut ws.g[..m * 3];
        let d0 = View::new(&ws.dgrad[0][..m * self.layers[0].outputs], m, self.layers[0].outputs);
        matmul(Dst::new(g, 3), d0, self.weights(0), 1.0, false);
        if self.arch.skip > 0 {
            let s = self.arch.skip;
            let layer = self.layers[s];
            let ds = View::new(&ws.dgrad[s][..m * layer.outputs], m, layer.outputs);
            matmul(Dst::new(g, 3), ds, self.weights(s).cols(layer.inputs - 3, 3), INV_SQRT2, true);
        }
    }

    /// Accumulates into `grad` (same layout as `params`) the gradient of a loss whose
    /// derivatives with respect to f and g of the batch in `ws` are `df` (rows) and `dg`
    /// (rows x 3). `ws` must hold the activations of `forward(.., true)` on that batch.
    pub fn backward(&self, ws: &mut Workspace, df: &[f32], dg: &[f32], grad: &mut [f32]) {
        self.backward_value(ws, df, grad);
        self.backward_gradient(ws, dg, grad);
    }

    /// Ordinary backprop of sum_i df_i f(x_i), top down.
    fn backward_value(&self, ws: &mut Workspace, df: &[f32], grad: &mut [f32]) {
        let m = ws.rows;
        let hidden = self.arch.hidden;
        let Workspace { x, acts, skip_input, scratch, .. } = ws;
        let [delta, next, ..] = scratch;
        // output layer
        let last = self.layers[hidden];
        let top = hidden - 1;
        let (gw, gb) = grad[last.weights..].split_at_mut(last.inputs);
        matmul(Dst::new(gw, last.inputs), View::new(&df[..m], m, 1).t(), View::new(&acts[top][..m * last.inputs], m, last.inputs), 1.0, true);
        gb[0] += df[..m].iter().map(|&v| v as f64).sum::<f64>() as f32;
        let w_last = &self.params[last.weights..last.bias];
        let width = last.inputs;
        let act_top = &acts[top];
        for_rows(&mut delta[..m * width], width, |i, row| {
            let a = &act_top[i * width..(i + 1) * width];
            for ((d, &w), &av) in row.iter_mut().zip(w_last).zip(a) {
                *d = if av > 0.0 { df[i] * w } else { 0.0 };
            }
        });
        for l in (0..hidden).rev() {
            let layer = self.layers[l];
            let d_l = View::new(&delta[..m * layer.outputs], m, layer.outputs);
            let input = self.stored_input(l, x, acts, skip_input, m);
            let (gw, gb) = grad[layer.weights..layer.bias + layer.outputs].split_at_mut(layer.inputs * layer.outputs);
            matmul(Dst::new(gw, layer.inputs), d_l.t(), View::new(input, m, layer.inputs), 1.0, true);
            column_sums(&delta[..m * layer.outputs], m, layer.outputs, gb, true);
            if l == 0 {
                break;
            }
            let inner = self.inner_inputs(l);
            let scale = if l == self.arch.skip { INV_SQRT2 } else { 1.0 };
            matmul(Dst::new(&mut next[..m * inner], inner), d_l, self.weights(l).cols(0, inner), scale, false);
            mask_inactive(&mut next[..m * inner], &acts[l - 1], inner);
            std::mem::swap(delta, next);
        }
    }

    /// Reverse of the spatial-gradient pass for sum_i dg_i . g(x_i), bottom up: the whole
    /// weight gradient of a loss of g alone (g does not depend on the biases except through
    /// the ReLU masks, which are piecewise constant).
    pub(crate) fn backward_gradient(&self, ws: &mut Workspace, dg: &[f32], grad: &mut [f32]) {
        let m = ws.rows;
        let hidden = self.arch.hidden;
        let Workspace { acts, dgrad, scratch, .. } = ws;
        let [_, _, adj, next_adj] = scratch;
        let dg = View::new(&dg[..m * 3], m, 3);
        let skip = self.arch.skip;
        // g = d_0 W_0 + [skip] d_s W_s[:, x] / sqrt 2
        let first = self.layers[0];
        matmul(Dst::new(&mut grad[first.weights..first.bias], 3), View::new(&dgrad[0][..m * first.outputs], m, first.outputs).t(), dg, 1.0, true);
        matmul(Dst::new(&mut adj[..m * first.outputs], first.outputs), dg, self.weights(0).t(), 1.0, false);
        if skip > 0 {
            let layer = self.layers[skip];
            let gw = &mut grad[layer.weights..layer.bias];
            let ds = View::new(&dgrad[skip][..m * layer.outputs], m, layer.outputs);
            matmul(Dst::cols_from(gw, layer.inputs, layer.inputs - 3), ds.t(), dg, INV_SQRT2, true);
        }
        #[allow(clippy::needless_range_loop)] // layer l and l + 1 are both indexed
        for l in 0..hidden {
            // adj holds dL/d d_l; mask it to get dL/d e_l (the pre-mask adjoint)
            let width = self.layers[l].outputs;
            mask_inactive(&mut adj[..m * width], &acts[l], width);
            let up = l + 1;
            let layer = self.layers[up];
            let inner = self.inner_inputs(up);
            let scale = if up == skip { INV_SQRT2 } else { 1.0 };
            let e = View::new(&adj[..m * inner], m, inner);
            if up == hidden {
                // d_out = 1 for every point: dW_last += column sums of the adjoint
                column_sums(&adj[..m * inner], m, inner, &mut grad[layer.weights..layer.bias], true);
                break;
            }
            let gw = &mut grad[layer.weights..layer.bias];
            let d_up = View::new(&dgrad[up][..m * layer.outputs], m, layer.outputs);
            matmul(Dst::cols_from(gw, layer.inputs, 0), d_up.t(), e, scale, true);
            matmul(Dst::new(&mut next_adj[..m * layer.outputs], layer.outputs), e, self.weights(up).cols(0, inner).t(), scale, false);
            if up == skip {
                let wx = self.weights(up).cols(layer.inputs - 3, 3);
                matmul(Dst::new(&mut next_adj[..m * layer.outputs], layer.outputs), dg, wx.t(), INV_SQRT2, true);
            }
            std::mem::swap(adj, next_adj);
        }
    }

    /// Evaluates f (and g when `g` is given) at `points`, in chunks, reusing `ws`.
    pub fn evaluate(&self, ws: &mut Workspace, points: &[[f32; 3]], f: &mut [f32], mut g: Option<&mut [[f32; 3]]>) {
        let chunk = ws.capacity;
        for (c, pts) in points.chunks(chunk).enumerate() {
            ws.load(pts);
            self.forward(ws, g.is_some());
            let start = c * chunk;
            f[start..start + pts.len()].copy_from_slice(&ws.f[..pts.len()]);
            if let Some(g) = g.as_deref_mut() {
                for (i, out) in g[start..start + pts.len()].iter_mut().enumerate() {
                    *out = [ws.g[3 * i], ws.g[3 * i + 1], ws.g[3 * i + 2]];
                }
            }
        }
    }
}

/// Zeroes the entries of `buf` (rows x `width`) whose ReLU was inactive (`act <= 0`).
fn mask_inactive(buf: &mut [f32], act: &[f32], width: usize) {
    for_rows(buf, width, |i, row| {
        for (d, &a) in row.iter_mut().zip(&act[i * width..(i + 1) * width]) {
            if a <= 0.0 {
                *d = 0.0;
            }
        }
    });
}

/// Writes the skip layer's input `[a, x] / sqrt 2` (a has `inner` columns).
fn build_skip_input(dst: &mut [f32], prev: &[f32], x: &[f32], inner: usize, m: usize) {
    let width = inner + 3;
    for_rows(&mut dst[..m * width], width, |i, row| {
        for (d, s) in row[..inner].iter_mut().zip(&prev[i * inner..(i + 1) * inner]) {
            *d = s * INV_SQRT2;
        }
        for c in 0..3 {
            row[inner + c] = x[i * 3 + c] * INV_SQRT2;
        }
    });
}

/// Preallocated buffers for batches of up to `capacity` points of one architecture.
#[derive(Debug, Clone)]
pub struct Workspace {
    capacity: usize,
    rows: usize,
    /// Points, row-major rows x 3.
    x: Vec<f32>,
    acts: Vec<Vec<f32>>,
    dgrad: Vec<Vec<f32>>,
    skip_input: Vec<f32>,
    scratch: [Vec<f32>; 4],
    /// f per point after `forward`.
    f: Vec<f32>,
    /// g per point (rows x 3) after `forward(.., true)`.
    g: Vec<f32>,
}

impl Workspace {
    /// Buffers for batches of up to `capacity` points.
    pub fn new(arch: Architecture, capacity: usize) -> Self {
        let big = capacity * arch.width;
        Self {
            capacity,
            rows: 0,
            x: vec![0.0; capacity * 3],
            acts: (0..arch.hidden).map(|_| vec![0.0; big]).collect(),
            dgrad: (0..arch.hidden).map(|_| vec![0.0; big]).collect(),
            skip_input: if arch.skip > 0 { vec![0.0; big] } else { Vec::new() },
            scratch: std::array::from_fn(|_| vec![0.0; big]),
            f: vec![0.0; capacity],
            g: vec![0.0; capacity * 3],
        }
    }

    /// Copies a batch of points in (at most `capacity`).
    pub fn load(&mut self, points: &[[f32; 3]]) {
        assert!(points.len() <= self.capacity, "batch larger than the workspace");
        self.rows = points.len();
        for (dst, p) in self.x.chunks_mut(3).zip(points) {
            dst.copy_from_slice(p);
        }
    }

    /// f of the current batch.
    pub fn f(&self) -> &[f32] {
        &self.f[..self.rows]
    }

    /// g of the current batch, rows x 3.
    pub fn g(&self) -> &[f32] {
        &self.g[..self.rows * 3]
    }
}
