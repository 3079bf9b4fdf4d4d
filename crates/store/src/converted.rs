//! A volume source over samples of any [`SampleType`]: the readers' side of the conversion
//! rule in [`crate::sample`].
//!
//! A reader yields raw samples through [`SampleSource`]; [`Converted::open`] chooses the
//! stored type, surveying the data in a first pass when the rule needs the values' range
//! (the reader is then opened twice), and converts slice by slice.

use std::path::{Path, PathBuf};

use crate::error::{InputError, Num};
use crate::sample::{Conversion, Rounding, SampleType, Scaling, Survey};
use crate::source::{VolumeMeta, VolumeSource};

/// What a sample source knows before reading: as [`VolumeMeta`], with the input's own
/// sample type.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleMeta {
    pub dims: [u64; 3],
    pub sample: SampleType,
    pub spacing: [f64; 3],
    pub origin: [f64; 3],
}

impl SampleMeta {
    /// Bytes in one z-slice of samples.
    pub fn slice_bytes(&self) -> usize {
        (self.dims[0] * self.dims[1]) as usize * self.sample.size()
    }
}

/// A volume read slice by slice as little-endian samples (z = 0, 1, …; x fastest).
pub trait SampleSource {
    fn sample_meta(&self) -> &SampleMeta;
    /// Fills `buf` (exactly `sample_meta().slice_bytes()` long) with the next slice.
    fn read_samples(&mut self, buf: &mut [u8]) -> Result<(), InputError>;
}

impl<T: SampleSource + ?Sized> SampleSource for Box<T> {
    fn sample_meta(&self) -> &SampleMeta {
        (**self).sample_meta()
    }
    fn read_samples(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        (**self).read_samples(buf)
    }
}

/// A zeroed buffer for one slice of samples, or an error if it cannot be allocated (the
/// dimensions come from the file).
fn slice_buffer(path: &Path, m: &SampleMeta) -> Result<Vec<u8>, InputError> {
    let [x, y, z] = m.dims;
    crate::writer::alloc_slice(m.slice_bytes()).ok_or_else(|| InputError::Format {
        path: path.to_path_buf(),
        what: format!(
            "cannot allocate {} bytes for one z-slice of the {x}x{y}x{z} {} input",
            m.slice_bytes(),
            m.sample
        ),
    })
}

/// A [`SampleSource`] converted to stored voxels by the rule of [`crate::sample`].
pub struct Converted<S> {
    path: PathBuf,
    inner: S,
    conversion: Conversion,
    meta: VolumeMeta,
    samples: Vec<u8>,
    z: u64,
    notes: Vec<String>,
}

impl<S: SampleSource> Converted<S> {
    /// Opens the source with `open` (twice when the rule needs a first pass over the data),
    /// applying `scaling`; refusals name `path`.
    pub fn open(
        path: &Path,
        mut open: impl FnMut() -> Result<S, InputError>,
        scaling: Scaling,
        rounding: Rounding,
    ) -> Result<Converted<S>, InputError> {
        let refuse = |what: String| InputError::Unsupported {
            path: path.to_path_buf(),
            what,
        };
        let mut inner = open()?;
        let m = inner.sample_meta().clone();
        let survey = if Conversion::needs_survey(m.sample, scaling, rounding) {
            let mut s = Survey::default();
            let mut buf = slice_buffer(path, &m)?;
            for _ in 0..m.dims[2] {
                inner.read_samples(&mut buf)?;
                s.add(m.sample, scaling, &buf);
            }
            inner = open()?;
            if inner.sample_meta() != &m {
                return Err(InputError::Format {
                    path: path.to_path_buf(),
                    what: "the file changed while it was read".into(),
                });
            }
            Some(s)
        } else {
            None
        };
        let conversion = Conversion::choose(m.sample, scaling, survey.as_ref(), rounding)
            .map_err(|r| refuse(r.0))?;
        let meta = VolumeMeta {
            dims: m.dims,
            voxel_type: conversion.to,
            spacing: m.spacing,
            origin: m.origin,
        };
        Ok(Converted {
            path: path.to_path_buf(),
            inner,
            conversion,
            meta,
            samples: Vec::new(),
            z: 0,
            notes: Vec::new(),
        })
    }

    /// Adds notes for the user ([`VolumeSource::notes`]).
    pub fn with_notes(mut self, notes: Vec<String>) -> Converted<S> {
        self.notes.extend(notes);
        self
    }

    /// The conversion chosen.
    pub fn conversion(&self) -> &Conversion {
        &self.conversion
    }
}

impl<S: SampleSource> VolumeSource for Converted<S> {
    fn meta(&self) -> &VolumeMeta {
        &self.meta
    }

    fn notes(&self) -> &[String] {
        &self.notes
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let z = self.z;
        self.z += 1;
        if self.conversion.is_identity() {
            return self.inner.read_samples(buf);
        }
        if self.samples.is_empty() {
            self.samples = slice_buffer(&self.path, self.inner.sample_meta())?;
        }
        self.inner.read_samples(&mut self.samples)?;
        self.conversion
            .apply(&self.samples, buf)
            .map_err(|(i, v)| InputError::Unsupported {
                path: self.path.clone(),
                what: format!(
                    "voxel ({}, {}, {z}): value {} × slope {} + intercept {} = {} does not fit \
                     {}, the stored type",
                    i as u64 % self.meta.dims[0],
                    i as u64 / self.meta.dims[0],
                    Num(self.conversion.from.get(&self.samples, i)),
                    Num(self.conversion.scaling.slope),
                    Num(self.conversion.scaling.intercept),
                    Num(v),
                    self.conversion.to
                ),
            })
    }
}
