//! Shape planning: checks a [`ModelConfig`] and computes each layer's output shape.

use super::*;
use crate::error::{CnnError, Result};

fn cfg_err(key: String, reason: String) -> CnnError {
    CnnError::Config(nav_core::ConfigError { key, reason })
}

impl ModelConfig {
    /// Checks the description and computes each layer's output shape; errors name
    /// `prefix.layers.<i>.<field>`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        self.plan(prefix).map(|_| ())
    }

    pub(super) fn plan(&self, prefix: &str) -> Result<Vec<Shape>> {
        let [c, h, w] = self.input;
        if c == 0 || h == 0 || w == 0 {
            return Err(cfg_err(
                format!("{prefix}.input"),
                format!("{:?} has a zero dimension", self.input),
            ));
        }
        if self.layers.is_empty() {
            return Err(cfg_err(
                format!("{prefix}.layers"),
                "a model needs at least one layer".into(),
            ));
        }
        let mut shape = Shape::Map(c, h, w);
        let mut shapes = Vec::with_capacity(self.layers.len());
        let mut flattened = false;
        for (i, layer) in self.layers.iter().enumerate() {
            let key = |f: &str| {
                format!(
                    "{prefix}.layers.{i}{}{f}",
                    if f.is_empty() { "" } else { "." }
                )
            };
            let conv = |s: &ConvSpec,
                        shape: Shape,
                        key: &dyn Fn(&str) -> String|
             -> Result<(usize, usize)> {
                let Shape::Map(c, h, w) = shape else {
                    return Err(cfg_err(
                        key(""),
                        "a convolution needs a feature map (it comes after flatten)".into(),
                    ));
                };
                if s.out == 0 {
                    return Err(cfg_err(key("out"), "0 output channels".into()));
                }
                if s.kernel == 0 || s.kernel > 15 {
                    return Err(cfg_err(
                        key("kernel"),
                        format!("{} must be in 1..=15", s.kernel),
                    ));
                }
                if s.stride == 0 || s.stride > 8 {
                    return Err(cfg_err(
                        key("stride"),
                        format!("{} must be in 1..=8", s.stride),
                    ));
                }
                if s.padding >= s.kernel {
                    return Err(cfg_err(
                        key("padding"),
                        format!("{} must be smaller than the kernel {}", s.padding, s.kernel),
                    ));
                }
                let cs = ConvShape {
                    cin: c,
                    cout: s.out,
                    kernel: s.kernel,
                    stride: s.stride,
                    padding: s.padding,
                    in_h: h,
                    in_w: w,
                };
                if cs.out_h() == 0 || cs.out_w() == 0 {
                    return Err(cfg_err(
                        key("kernel"),
                        format!("kernel {} does not fit the {h} x {w} input", s.kernel),
                    ));
                }
                Ok((cs.out_h(), cs.out_w()))
            };
            shape = match layer {
                LayerSpec::Conv {
                    out,
                    kernel,
                    stride,
                    padding,
                } => {
                    let s = ConvSpec {
                        out: *out,
                        kernel: *kernel,
                        stride: *stride,
                        padding: *padding,
                    };
                    let (oh, ow) = conv(&s, shape, &key)?;
                    Shape::Map(*out, oh, ow)
                }
                LayerSpec::MultiScale { branches } => {
                    if branches.is_empty() {
                        return Err(cfg_err(key("branches"), "needs at least one branch".into()));
                    }
                    let mut total = 0;
                    let mut size = None;
                    for (j, b) in branches.iter().enumerate() {
                        let bkey = |f: &str| {
                            format!(
                                "{prefix}.layers.{i}.branches.{j}{}{f}",
                                if f.is_empty() { "" } else { "." }
                            )
                        };
                        let hw = conv(b, shape, &bkey)?;
                        if size.is_some_and(|s| s != hw) {
                            return Err(cfg_err(
                                bkey(""),
                                format!(
                                    "output {hw:?} differs from branch 0's {:?}; choose stride/padding so sizes match",
                                    size.unwrap_or(hw)
                                ),
                            ));
                        }
                        size = Some(hw);
                        total += b.out;
                    }
                    let (oh, ow) = size.unwrap_or((0, 0));
                    Shape::Map(total, oh, ow)
                }
                LayerSpec::Relu {} => shape,
                LayerSpec::MaxPool { kernel, stride } => {
                    let Shape::Map(c, h, w) = shape else {
                        return Err(cfg_err(key(""), "max_pool needs a feature map".into()));
                    };
                    if *kernel == 0 || *stride == 0 {
                        return Err(cfg_err(
                            key("kernel"),
                            "kernel and stride must be positive".into(),
                        ));
                    }
                    let ps = PoolShape {
                        c,
                        in_h: h,
                        in_w: w,
                        kernel: *kernel,
                        stride: *stride,
                    };
                    if ps.out_h() == 0 || ps.out_w() == 0 {
                        return Err(cfg_err(
                            key("kernel"),
                            format!("window {kernel} does not fit {h} x {w}"),
                        ));
                    }
                    Shape::Map(c, ps.out_h(), ps.out_w())
                }
                LayerSpec::Flatten {} => {
                    if flattened {
                        return Err(cfg_err(key(""), "flatten appears twice".into()));
                    }
                    flattened = true;
                    Shape::Vector(shape.len() + self.aux_inputs)
                }
                LayerSpec::Linear { out } => {
                    let Shape::Vector(_) = shape else {
                        return Err(cfg_err(
                            key(""),
                            "linear needs a vector: put a flatten layer before it".into(),
                        ));
                    };
                    if *out == 0 {
                        return Err(cfg_err(key("out"), "0 outputs".into()));
                    }
                    Shape::Vector(*out)
                }
            };
            shapes.push(shape);
        }
        if !flattened && self.aux_inputs > 0 {
            return Err(cfg_err(
                format!("{prefix}.aux_inputs"),
                "aux inputs need a flatten layer to join".into(),
            ));
        }
        if !matches!(shape, Shape::Vector(_)) {
            return Err(cfg_err(
                format!("{prefix}.layers"),
                "the last layer must produce a vector (end with flatten/linear)".into(),
            ));
        }
        Ok(shapes)
    }

    /// Number of outputs (Q-values) of the last layer.
    pub fn outputs(&self) -> Result<usize> {
        let shapes = self.plan("model")?;
        Ok(shapes.last().map_or(0, |s| s.len()))
    }
}
