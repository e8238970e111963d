//! How observations are stored: one codec per local-map channel ([`PlaneCodec`]), and the
//! observation codec ([`ObsCodec`]) that packs a whole frame.

use nav_grid::{Channel, LocalMapConfig};

/// How one channel plane is stored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlaneCodec {
    /// 2 bits per cell: exactly 0, exactly 1, or anything else stored as `unknown`.
    Tri {
        /// The value decoded for the third state.
        unknown: f32,
    },
    /// 1 bit per cell: value ≥ 0.5 is 1, else 0.
    Bit,
    /// 8 bits per cell: `round(clamp(v, 0, 1) · 255)`.
    U8,
}

impl PlaneCodec {
    pub(super) fn bytes(&self, cells: usize) -> usize {
        match self {
            PlaneCodec::Tri { .. } => cells.div_ceil(4),
            PlaneCodec::Bit => cells.div_ceil(8),
            PlaneCodec::U8 => cells,
        }
    }

    pub(super) fn encode(&self, x: &[f32], out: &mut [u8]) {
        match *self {
            PlaneCodec::Tri { .. } => {
                out.fill(0);
                for (i, &v) in x.iter().enumerate() {
                    let code = if v == 0.0 {
                        0u8
                    } else if v == 1.0 {
                        1
                    } else {
                        2
                    };
                    out[i / 4] |= code << (2 * (i % 4));
                }
            }
            PlaneCodec::Bit => {
                out.fill(0);
                for (i, &v) in x.iter().enumerate() {
                    out[i / 8] |= u8::from(v >= 0.5) << (i % 8);
                }
            }
            PlaneCodec::U8 => {
                for (o, &v) in out.iter_mut().zip(x) {
                    *o = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
                }
            }
        }
    }

    pub(super) fn decode(&self, b: &[u8], out: &mut [f32]) {
        match *self {
            PlaneCodec::Tri { unknown } => {
                let lut = [0.0, 1.0, unknown, unknown];
                for (i, o) in out.iter_mut().enumerate() {
                    *o = lut[((b[i / 4] >> (2 * (i % 4))) & 3) as usize];
                }
            }
            PlaneCodec::Bit => {
                for (i, o) in out.iter_mut().enumerate() {
                    *o = f32::from((b[i / 8] >> (i % 8)) & 1);
                }
            }
            PlaneCodec::U8 => {
                for (o, &v) in out.iter_mut().zip(b) {
                    *o = f32::from(v) * (1.0 / 255.0);
                }
            }
        }
    }
}

/// How one observation (C planes of `cells` values, plus the low-dimensional state) is stored.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsCodec {
    planes: Vec<PlaneCodec>,
    cells: usize,
    offsets: Vec<usize>,
    bytes: usize,
}

impl ObsCodec {
    /// A codec for planes of `cells` values each.
    pub fn new(planes: Vec<PlaneCodec>, cells: usize) -> Self {
        let mut offsets = Vec::with_capacity(planes.len());
        let mut bytes = 0;
        for p in &planes {
            offsets.push(bytes);
            bytes += p.bytes(cells);
        }
        Self {
            planes,
            cells,
            offsets,
            bytes,
        }
    }

    /// The codec matching a local-map configuration's channels.
    pub fn for_local_map(cfg: &LocalMapConfig) -> Self {
        let planes = cfg
            .channels
            .iter()
            .map(|c| match c {
                Channel::Occupancy => PlaneCodec::Tri {
                    unknown: cfg.unknown_value,
                },
                Channel::PreviousOccupancy | Channel::Robot => PlaneCodec::Bit,
                Channel::Goal => PlaneCodec::U8,
            })
            .collect();
        Self::new(planes, cfg.size * cfg.size)
    }

    /// f32 values of one observation map.
    pub fn map_len(&self) -> usize {
        self.planes.len() * self.cells
    }

    /// Bytes one observation map takes.
    pub fn bytes(&self) -> usize {
        self.bytes
    }

    /// Encodes `map` (length [`ObsCodec::map_len`]) into `out` (length [`ObsCodec::bytes`]).
    pub fn encode(&self, map: &[f32], out: &mut [u8]) {
        let n = self.cells;
        for (k, p) in self.planes.iter().enumerate() {
            let end = self.offsets.get(k + 1).copied().unwrap_or(self.bytes);
            p.encode(&map[k * n..(k + 1) * n], &mut out[self.offsets[k]..end]);
        }
    }

    /// Decodes into `out` (length [`ObsCodec::map_len`]).
    pub fn decode(&self, bytes: &[u8], out: &mut [f32]) {
        let n = self.cells;
        for (k, p) in self.planes.iter().enumerate() {
            let end = self.offsets.get(k + 1).copied().unwrap_or(self.bytes);
            p.decode(&bytes[self.offsets[k]..end], &mut out[k * n..(k + 1) * n]);
        }
    }
}
