//! `Terrain`: an immutable heightfield shared by every simulation built on it.

use std::sync::Arc;

use numpy::{IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use terrain_sim::terrain::{generate, roughness_map, slope_map, TerrainConfig};
use terrain_sim::walls::Wall;
use terrain_sim::{Heightfield, SimError};

use crate::errors::guard;

/// A wall as Python passes it: `(x0, y0, x1, y1, height)` in metres.
type WallTuple = (f64, f64, f64, f64, f64);

/// A heightfield in metres (`heights[row, col]`, row ↔ y, col ↔ x, origin at the grid
/// centre) with its surface-class map. Immutable; cheap to share between simulations.
#[pyclass(name = "Terrain", module = "scppl._native", frozen)]
pub struct PyTerrain {
    pub(crate) inner: Arc<Heightfield>,
}

fn grid<'py, T: numpy::Element>(
    py: Python<'py>,
    hf: &Heightfield,
    v: Vec<T>,
) -> Bound<'py, PyArray2<T>> {
    v.into_pyarray(py)
        .reshape([hf.rows(), hf.cols()])
        .expect("rows*cols matches the grid")
}

#[pymethods]
impl PyTerrain {
    /// Procedural terrain from a seed (`size` and `cell_size` in metres, `difficulty` in
    /// [0, 1]), with rock `walls` laid over it: `(x0, y0, x1, y1, height)` in metres each.
    #[staticmethod]
    #[pyo3(signature = (seed, *, size=100.0, cell_size=0.25, difficulty=1.0, walls=None))]
    fn generate(
        py: Python<'_>,
        seed: u64,
        size: f32,
        cell_size: f32,
        difficulty: f32,
        walls: Option<Vec<WallTuple>>,
    ) -> PyResult<Self> {
        let walls = walls
            .unwrap_or_default()
            .into_iter()
            .map(|(x0, y0, x1, y1, height)| Wall {
                a: [x0, y0],
                b: [x1, y1],
                height,
            })
            .collect();
        let cfg = TerrainConfig {
            size,
            cell_size,
            difficulty,
            walls,
        };
        let hf = py.detach(|| guard(|| generate(seed, &cfg)))?;
        Ok(Self {
            inner: Arc::new(hf),
        })
    }

    /// Terrain from a user array of heights in metres, `cell_size` in metres.
    #[staticmethod]
    #[pyo3(signature = (heights, cell_size))]
    fn from_array(heights: PyReadonlyArray2<'_, f32>, cell_size: f32) -> PyResult<Self> {
        let view = heights.as_array();
        let (rows, cols) = view.dim();
        let data: Vec<f32> = view.iter().copied().collect();
        let hf = guard(|| Ok::<_, SimError>(Heightfield::new(rows, cols, cell_size, data)?))?;
        Ok(Self {
            inner: Arc::new(hf),
        })
    }

    /// Heights (rows, cols) float32 in metres (a copy).
    #[getter]
    fn heights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        grid(py, &self.inner, self.inner.heights().to_vec())
    }

    /// Surface classes (rows, cols) uint8: 0 grass, 1 dirt, 2 gravel, 3 rock.
    #[getter]
    fn surface<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<u8>> {
        let codes = self.inner.surface().iter().map(|s| *s as u8).collect();
        grid(py, &self.inner, codes)
    }

    /// Slope of every sample in radians, (rows, cols).
    fn slope_map<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        grid(py, &self.inner, slope_map(&self.inner))
    }

    /// Roughness of every sample in metres, (rows, cols).
    fn roughness_map<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        grid(py, &self.inner, roughness_map(&self.inner))
    }

    /// Grid spacing in metres.
    #[getter]
    fn cell_size(&self) -> f32 {
        self.inner.cell_size()
    }

    /// (rows, cols).
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.inner.rows(), self.inner.cols())
    }

    /// Bilinear surface height at world (x, y) in metres.
    fn height_at(&self, x: f32, y: f32) -> f32 {
        self.inner.height_at(x, y)
    }

    /// Whether world (x, y) lies on the grid.
    fn contains(&self, x: f32, y: f32) -> bool {
        self.inner.contains(x, y)
    }

    fn __repr__(&self) -> String {
        format!(
            "Terrain({}x{} at {} m, {:.1}..{:.1} m)",
            self.inner.rows(),
            self.inner.cols(),
            self.inner.cell_size(),
            self.inner.min_height(),
            self.inner.max_height()
        )
    }
}
