//! The model description: layers as TOML (`[model]`), their fields and the paper's network.

/// One convolution branch or layer: output channels, square kernel, stride, zero padding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvSpec {
    /// Output channels.
    pub out: usize,
    /// Kernel side.
    pub kernel: usize,
    /// Stride.
    pub stride: usize,
    /// Zero padding on each side.
    pub padding: usize,
}

/// One layer of a model description.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LayerSpec {
    /// A convolution.
    Conv {
        /// Output channels.
        out: usize,
        /// Kernel side.
        kernel: usize,
        /// Stride.
        stride: usize,
        /// Zero padding.
        padding: usize,
    },
    /// Parallel convolutions over the same input, concatenated over channels (eq. 2); all
    /// branches must produce the same spatial size.
    MultiScale {
        /// The branches, in channel order.
        branches: Vec<ConvSpec>,
    },
    /// Rectified linear unit (no fields; `{}` so that stray keys are rejected).
    Relu {},
    /// Max pooling without padding.
    MaxPool {
        /// Window side.
        kernel: usize,
        /// Stride.
        stride: usize,
    },
    /// Flatten to a vector and append the auxiliary inputs.
    Flatten {},
    /// Fully connected layer.
    Linear {
        /// Output features.
        out: usize,
    },
}

/// Weight initialisation (biases start at 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// He/Kaiming uniform for ReLU nets: U(±√(6 / fan_in)).
    Kaiming,
    /// Glorot/Xavier uniform: U(±√(6 / (fan_in + fan_out))).
    Xavier,
}

/// A model description (`[model]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Input tensor shape per sample: channels, height, width.
    pub input: [usize; 3],
    /// Low-dimensional inputs appended at `flatten` (0 = none).
    pub aux_inputs: usize,
    /// Weight initialisation.
    pub init: Init,
    /// Layers, in order.
    pub layers: Vec<LayerSpec>,
}

/// The paper's multi-scale Q-network (the `[model]` table of `nav`'s default configuration,
/// checked equal to it by a test of `nav-experiments`): parallel 3x3 and 5x5 convolutions of a
/// 4 x 64 x 64 local map, two strided 3x3 convolutions, a 128-unit head, 15 Q-values.
pub const PAPER_MODEL_TOML: &str = r#"
input = [4, 64, 64]
aux_inputs = 0
init = "kaiming"

[[layers]]
kind = "multi_scale"
branches = [
  { out = 8, kernel = 3, stride = 2, padding = 1 },
  { out = 8, kernel = 5, stride = 2, padding = 2 },
]
[[layers]]
kind = "relu"
[[layers]]
kind = "conv"
out = 32
kernel = 3
stride = 2
padding = 1
[[layers]]
kind = "relu"
[[layers]]
kind = "conv"
out = 32
kernel = 3
stride = 2
padding = 1
[[layers]]
kind = "relu"
[[layers]]
kind = "flatten"
[[layers]]
kind = "linear"
out = 128
[[layers]]
kind = "relu"
[[layers]]
kind = "linear"
out = 15
"#;

impl ModelConfig {
    /// The paper's network ([`PAPER_MODEL_TOML`]): 279,199 parameters, no auxiliary inputs.
    pub fn paper() -> Self {
        #[allow(clippy::expect_used)]
        toml::from_str(PAPER_MODEL_TOML).expect("PAPER_MODEL_TOML is valid (tested)")
    }
}
