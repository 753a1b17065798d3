//! The software camera: one ray per pixel through the body pose, shaded terrain,
//! green goal spheres, a sky gradient and distance fog.
//!
//! Camera frame: x along the optical axis, y to the image's left, z to its top
//! (the body-frame convention), so a level mount looks along body x.

use parry3d::math::{Mat3, Pose, Rotation, Vector};

use crate::error::{check_len, check_pose, check_range};
use crate::horizon::{Heading, Horizon};
use crate::raycast::{march_from, ray_sphere, triangle_normal};
use crate::{Heightfield, Scene, SensorError, Sphere, SurfaceClass};

/// Sky colour at the horizon (RGB). Sky pixels are exactly
/// `SKY_HORIZON + (SKY_ZENITH − SKY_HORIZON) · s`, rounded, with `s` = the world
/// z of the pixel's ray clamped to [0, 1].
pub const SKY_HORIZON: [u8; 3] = [190, 210, 235];
/// Sky colour straight up (RGB).
pub const SKY_ZENITH: [u8; 3] = [70, 120, 200];
/// Unlit colour of each surface class, indexed by its `u8` code (RGB).
pub const GROUND_COLOURS: [[u8; 3]; 4] = [
    [74, 128, 50],   // grass
    [128, 94, 60],   // dirt
    [136, 132, 124], // gravel
    [96, 90, 86],    // rock
];
/// [`GROUND_COLOURS`] as floats, for shading.
const GROUND_LINEAR: [Vector; 4] = [
    rgb(GROUND_COLOURS[0]),
    rgb(GROUND_COLOURS[1]),
    rgb(GROUND_COLOURS[2]),
    rgb(GROUND_COLOURS[3]),
];
/// Unlit colour of goal spheres (RGB).
pub const GOAL_COLOUR: [u8; 3] = [30, 230, 40];

/// Unit direction towards the sun (world frame).
const SUN: Vector = Vector::new(0.372_597_15, 0.279_447_86, 0.884_918_2);
/// Share of the terrain's light that is ambient rather than from the sun.
const AMBIENT: f32 = 0.35;
/// Goal markers glow, so they stay green from every side.
const GOAL_AMBIENT: f32 = 0.8;
/// Fog grows as (distance / max_range)^FOG_POWER, reaching the sky colour at the
/// far plane so the cut-off never shows.
const FOG_POWER: i32 = 2;

/// Camera settings. Angles in radians, distances in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraConfig {
    /// Image width in pixels (default 64).
    pub width: usize,
    /// Image height in pixels (default 64); pixels are square.
    pub height: usize,
    /// Horizontal field of view (default 90° = π/2 rad).
    pub hfov: f32,
    /// Body → camera pose (default 0.2 m forward, 0.3 m up, pitched down 10°).
    pub mount: Pose,
    /// Far plane in metres (default 60); fog reaches the sky colour there.
    pub max_range: f32,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            width: 64,
            height: 64,
            hfov: std::f32::consts::FRAC_PI_2,
            // Positive pitch about y tips the optical axis down (REP-103).
            mount: Pose::from_parts(
                Vector::new(0.2, 0.0, 0.3),
                Rotation::from_rotation_y(10f32.to_radians()),
            ),
            max_range: 60.0,
        }
    }
}

impl CameraConfig {
    /// Checks every field, naming the first bad one and its allowed range.
    pub fn validate(&self) -> Result<(), SensorError> {
        for (field, v) in [("camera.width", self.width), ("camera.height", self.height)] {
            if !(1..=4096).contains(&v) {
                return Err(SensorError::InvalidConfig {
                    field,
                    value: v.to_string(),
                    allowed: "1..=4096 pixels",
                });
            }
        }
        check_range("camera.hfov", self.hfov, 1e-3, 3.1, "[0.001, 3.1] rad")?;
        check_range(
            "camera.max_range",
            self.max_range,
            1e-2,
            1e4,
            "[0.01, 10000] m",
        )?;
        check_pose("camera.mount", &self.mount)
    }
}

/// A pinhole camera with its per-pixel ray directions precomputed.
#[derive(Clone, Debug)]
pub struct Camera {
    config: CameraConfig,
    /// Unit ray direction of every pixel in the camera frame, row-major from the top-left.
    dirs: Vec<Vector>,
    /// Focal length in pixels.
    focal: f32,
}

impl Camera {
    /// Validates `config` and precomputes the pixel rays.
    pub fn new(config: CameraConfig) -> Result<Self, SensorError> {
        config.validate()?;
        let (w, h) = (config.width, config.height);
        let f = 0.5 * w as f32 / (0.5 * config.hfov).tan();
        let mut dirs = Vec::with_capacity(w * h);
        for row in 0..h {
            for col in 0..w {
                let px = col as f32 + 0.5 - 0.5 * w as f32;
                let py = row as f32 + 0.5 - 0.5 * h as f32;
                dirs.push(Vector::new(f, -px, -py).normalize());
            }
        }
        Ok(Self {
            config,
            dirs,
            focal: f,
        })
    }

    /// The configuration this camera was built with.
    pub fn config(&self) -> &CameraConfig {
        &self.config
    }

    /// Length of the output buffer: `3 · width · height`.
    pub fn buffer_len(&self) -> usize {
        3 * self.config.width * self.config.height
    }

    /// Renders the scene from the robot at `body_pose` (body → world).
    ///
    /// Writes RGB uint8 channel-first, `out[ch·H·W + row·W + col]`, row 0 at the
    /// top; `out.len()` must be [`Camera::buffer_len`]. Allocates nothing.
    pub fn render(
        &self,
        scene: &Scene,
        body_pose: &Pose,
        out: &mut [u8],
    ) -> Result<(), SensorError> {
        self.frame(scene, body_pose)?
            .render_columns(0..self.config.width, out)
    }

    /// The frame seen from the robot at `body_pose`, to render a range of columns at
    /// a time ([`Frame::render_columns`]), on as many threads as there are `Frame`s.
    pub fn frame<'a>(
        &'a self,
        scene: &'a Scene,
        body_pose: &Pose,
    ) -> Result<Frame<'a>, SensorError> {
        check_pose("body_pose", body_pose)?;
        let cam = *body_pose * self.config.mount;
        let rot = Mat3::from_quat(cam.rotation);
        let origin = cam.translation;
        Ok(Frame {
            camera: self,
            scene,
            rot,
            origin,
            horizon: Horizon::new(&scene.terrain, origin, self.config.max_range),
            goals: Goals::new(&scene.spheres, origin, self.config.max_range, &rot, self),
            below: Below::new(&scene.terrain, origin),
        })
    }

    /// Colour (0–255 floats) seen along the unit world ray `origin + t·d`, the
    /// ray of pixel column `col` in a row where the spheres in mask `active` may show.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn shade(
        &self,
        scene: &Scene,
        horizon: &mut Horizon,
        below: &mut Below,
        goals: &Goals,
        active: u32,
        col: i32,
        origin: Vector,
        d: Vector,
    ) -> Vector {
        let far = self.config.max_range;
        let hf = &*scene.terrain;
        let mut t_hit = far;
        let mut surf = None;
        let slot = col as usize % STRIP;
        let heading = Heading::new(d);
        // Where the march starts, and whether it may climb the pyramid.
        let start = match &heading {
            // (Nearly) straight down or up: march it all, cell by cell.
            None => Some((0.0, false)),
            // A start lent by the pixel below lies a hair before the hit, past where
            // the horizon bounds could start the ray; only unlent rays consult them.
            // Rays near the horizon pass over long stretches of open terrain, where
            // climbing the pyramid pays; steeper rays hit within a few cells.
            Some(h) => match below.start(slot, h) {
                lent if lent > 0.0 => Some(lent),
                _ => horizon.start(h),
            }
            .map(|t0| (t0, d.z > -0.05)),
        };
        let hit = start.and_then(|(t0, skip)| {
            if skip {
                march_from::<true>(hf, origin, d, t0, far)
            } else {
                march_from::<false>(hf, origin, d, t0, far)
            }
        });
        below.record(slot, heading.as_ref(), hit.map(|h| h.t));
        if let Some(h) = hit {
            t_hit = h.t;
            let base = GROUND_LINEAR[hf.surface()[h.nearest] as usize];
            surf = Some((base, triangle_normal(hf, &h), AMBIENT));
        }
        let sphere = if active != 0 || !goals.rest.is_empty() {
            goals.hit(active, col, origin, d, t_hit)
        } else {
            None
        };
        if let Some((t, normal)) = sphere {
            t_hit = t;
            surf = Some((rgb(GOAL_COLOUR), normal, GOAL_AMBIENT));
        }
        let sky = sky_colour(d.z);
        match surf {
            None => sky,
            Some((base, normal, ambient)) => {
                let lit = base * (ambient + (1.0 - ambient) * normal.dot(SUN).max(0.0));
                let fog = (t_hit / far).min(1.0).powi(FOG_POWER);
                lit + (sky - lit) * fog
            }
        }
    }
}

/// One frame's set-up, shared by the column ranges rendered through it: the pose,
/// the goal spheres in view and the horizon bounds filled so far.
pub struct Frame<'a> {
    camera: &'a Camera,
    scene: &'a Scene,
    /// Camera → world rotation, and the camera's position.
    rot: Mat3,
    origin: Vector,
    horizon: Horizon<'a>,
    goals: Goals<'a>,
    below: Below,
}

impl Frame<'_> {
    /// Renders the pixel columns `cols` into `out`, laid out as a frame of `C =
    /// cols.len()` columns: `out[ch·H·C + row·C + (col − cols.start)]`, `3·H·C` bytes.
    /// Each column comes out exactly as in a whole frame, whichever `Frame` renders it.
    pub fn render_columns(
        &mut self,
        cols: std::ops::Range<usize>,
        out: &mut [u8],
    ) -> Result<(), SensorError> {
        let cfg = &self.camera.config;
        let (w, h) = (cfg.width, cfg.height);
        if cols.start >= cols.end || cols.end > w {
            return Err(SensorError::InvalidConfig {
                field: "cols",
                value: format!("{cols:?}"),
                allowed: "a non-empty range within 0..width",
            });
        }
        let wc = cols.len();
        check_len("camera", 3 * h * wc, out.len())?;
        let n = h * wc;
        let (r, rest) = out.split_at_mut(n);
        let (g, b) = rest.split_at_mut(n);
        // Strips of columns, each from the bottom row up, so every pixel's lower
        // neighbour is done first and can lend it a start (see [`Below`]).
        for col0 in cols.clone().step_by(STRIP) {
            let strip = col0..(col0 + STRIP).min(cols.end);
            self.below.clear();
            let mut colours = [[0.0f32; STRIP]; 3];
            for row in (0..h).rev() {
                // The kept spheres whose pixel box spans this row.
                let active = self.goals.active_in_row(row as i32);
                for (k, col) in strip.clone().enumerate() {
                    let d = self.rot * self.camera.dirs[row * w + col];
                    let c = self.camera.shade(
                        self.scene,
                        &mut self.horizon,
                        &mut self.below,
                        &self.goals,
                        active,
                        col as i32,
                        self.origin,
                        d,
                    );
                    (colours[0][k], colours[1][k], colours[2][k]) = (c.x, c.y, c.z);
                }
                // Rounded to bytes a row at a time; colours are within [0, 255] by
                // construction.
                let at = row * wc + strip.start - cols.start;
                let span = at..at + strip.len();
                for (plane, c) in [&mut *r, &mut *g, &mut *b].into_iter().zip(&colours) {
                    for (o, v) in plane[span.clone()].iter_mut().zip(c) {
                        *o = to_byte(*v);
                    }
                }
            }
        }
        Ok(())
    }
}

/// Goal spheres that can show in a frame, with the per-frame half of the ray
/// test done once (the first [`Goals::CAP`]; any beyond take the general test).
///
/// Each kept sphere also has a conservative box of the pixels it can cover
/// (its exact image, widened by a pixel), so the per-pixel test runs only inside it.
struct Goals<'a> {
    /// (origin − centre, |origin − centre|² − r², centre, 1 / r) per sphere kept.
    near: [(Vector, f32, Vector, f32); Goals::CAP],
    /// Pixel box per sphere kept: first and last column, first and last row.
    boxes: [[i32; 4]; Goals::CAP],
    len: usize,
    rest: &'a [Sphere],
}

impl<'a> Goals<'a> {
    const CAP: usize = 16;

    /// Spheres seen from `origin` out to `far`, for a camera with rotation `rot`
    /// (camera → world).
    fn new(spheres: &'a [Sphere], origin: Vector, far: f32, rot: &Mat3, cam: &Camera) -> Self {
        let (first, rest) = spheres.split_at(spheres.len().min(Self::CAP));
        let mut g = Self {
            near: [(Vector::ZERO, 0.0, Vector::ZERO, 0.0); Self::CAP],
            boxes: [[0; 4]; Self::CAP],
            len: 0,
            rest,
        };
        let to_cam = rot.transpose();
        for s in first {
            let oc = origin - s.center;
            let c = oc.dot(oc) - s.radius * s.radius;
            // Rays from inside never hit; spheres beyond the far plane never show.
            if c >= 0.0 && oc.length() - s.radius <= far {
                let Some(b) = pixel_box(to_cam * (s.center - origin), s.radius, cam) else {
                    continue; // wholly behind the image plane
                };
                g.near[g.len] = (oc, c, s.center, 1.0 / s.radius);
                g.boxes[g.len] = b;
                g.len += 1;
            }
        }
        g
    }

    /// Bit `i` set where kept sphere `i`'s pixel box spans `row`.
    #[inline]
    fn active_in_row(&self, row: i32) -> u32 {
        let mut m = 0;
        for (i, b) in self.boxes[..self.len].iter().enumerate() {
            m |= ((b[2] <= row && row <= b[3]) as u32) << i;
        }
        m
    }

    /// Nearest sphere hit of the unit ray before `t_max`: (t, outward normal).
    /// `active` and `col` say which kept spheres the pixel's box test lets through.
    #[inline]
    fn hit(
        &self,
        active: u32,
        col: i32,
        origin: Vector,
        d: Vector,
        t_max: f32,
    ) -> Option<(f32, Vector)> {
        let mut best = None;
        let mut t_max = t_max;
        let mut m = active;
        while m != 0 {
            let i = m.trailing_zeros() as usize;
            m &= m - 1;
            let [c0, c1, ..] = self.boxes[i];
            if col < c0 || col > c1 {
                continue;
            }
            let (oc, c, center, inv_r) = self.near[i];
            let b = oc.dot(d);
            let disc = b * b - c;
            if b < 0.0 && disc >= 0.0 {
                let t = -b - disc.sqrt();
                if t < t_max {
                    t_max = t;
                    best = Some((t, (origin + d * t - center) * inv_r));
                }
            }
        }
        for s in self.rest {
            if let Some(t) = ray_sphere(origin, d, s, t_max) {
                t_max = t;
                best = Some((t, (origin + d * t - s.center) / s.radius));
            }
        }
        best
    }
}

/// Columns per strip of the render loop: the width of [`Below`]'s memory.
const STRIP: usize = 64;

/// What the ray of the pixel below proved, per column of a strip: a start bound
/// from coherence between vertically neighbouring pixels.
///
/// Ray `d'` of the pixel below hit the terrain at horizontal distance `s'`, so it
/// passed above the surface for every horizontal distance `s < s'`. Ray `d`, one
/// pixel up, has horizontal direction `u` and slope `m` (rise per horizontal metre)
/// against `u'`, `m'` of `d'`. At each horizontal distance `s` the two rays' points
/// lie `s·|u − u'|` apart horizontally and `s·(m − m')` apart in height, and the
/// surface rises at most `G` (its [`Heightfield::max_slope`]) per metre between
/// them. So where `m − m' ≥ G·|u − u'|`, `d` too is above the surface for every
/// `s < s'`, and its march may start there: the hit is unchanged, only found sooner.
/// (`d'` stays inside the grid up to its hit when the camera is inside it, so
/// the surface exists along both points' segment.)
struct Below {
    /// Per column: `(u'x, u'y, m', s')`; `s' ≤ 0` when there is nothing to lend.
    lent: [[f32; 4]; STRIP],
    /// `G²`.
    g2: f32,
    /// False when the camera is off the grid: then nothing is ever lent.
    lends: bool,
}

impl Below {
    fn new(hf: &Heightfield, origin: Vector) -> Self {
        let (x, y) = (origin.x, origin.y);
        let inside = (hf.x_of_col(0)..=hf.x_of_col(hf.cols() - 1)).contains(&x)
            && (hf.y_of_row(0)..=hf.y_of_row(hf.rows() - 1)).contains(&y);
        Self {
            lent: [[0.0; 4]; STRIP],
            g2: hf.max_slope() * hf.max_slope(),
            lends: inside,
        }
    }

    /// Forgets every column (a new strip starts at its bottom row).
    fn clear(&mut self) {
        for l in &mut self.lent {
            l[3] = 0.0;
        }
    }

    /// Earliest `t` at which the ray along `h` in column `slot` can meet the
    /// terrain, by what the pixel below proved (0 when it proved nothing usable).
    #[inline]
    fn start(&self, slot: usize, h: &Heading) -> f32 {
        let [ux, uy, m, s] = self.lent[slot];
        let (dm, ex, ey) = (h.m - m, h.u[0] - ux, h.u[1] - uy);
        if s > 0.0 && dm > 0.0 && dm * dm >= self.g2 * (ex * ex + ey * ey) {
            // A hair short of s', for the rounding in s' and in this ray's t.
            s * (1.0 - 1e-4) * h.inv_h
        } else {
            0.0
        }
    }

    /// Keeps what the ray along `h` (`None`: a vertical one) of column `slot`
    /// proved: its terrain hit at `t`, if any.
    #[inline]
    fn record(&mut self, slot: usize, h: Option<&Heading>, t: Option<f32>) {
        self.lent[slot] = match (h, t) {
            (Some(h), Some(t)) if self.lends => [h.u[0], h.u[1], h.m, t * h.horiz],
            _ => [0.0; 4],
        };
    }
}

/// Conservative pixel box `[col0, col1, row0, row1]` of a sphere with centre `q`
/// (camera frame) and radius `r`; `None` when no pixel ray can reach it (every
/// pixel ray points forward, +x). A sphere reaching behind the camera gets the
/// whole image.
fn pixel_box(q: Vector, r: f32, cam: &Camera) -> Option<[i32; 4]> {
    let (w, h) = (cam.config.width as i32, cam.config.height as i32);
    let whole = Some([0, w - 1, 0, h - 1]);
    if q.x < -r {
        return None;
    }
    // Keep a margin so rounding near the silhouette never drops a pixel.
    if q.x <= 1.01 * r {
        return whole;
    }
    // Image coordinate −f·a/x over the sphere is extreme on the rays from the
    // camera tangent to the circle of the sphere in the (x, a) plane: at the
    // angles atan2(a, x) ± asin(r / |(x, a)|), all inside (−π/2, π/2) here.
    let f = cam.focal;
    let range = |a: f32| {
        let rho = (q.x * q.x + a * a).sqrt();
        let (th, dl) = (a.atan2(q.x), (r / rho).min(1.0).asin());
        let (lo, hi) = (-f * (th + dl).tan(), -f * (th - dl).tan());
        // Pixel k's centre sits at k + 0.5 − n/2; one pixel of slack each side.
        (lo, hi)
    };
    let to_index = |x: f32, n: i32, up: bool| {
        let k = x + 0.5 * n as f32 - 0.5;
        let k = if up { k.ceil() + 1.0 } else { k.floor() - 1.0 };
        k.clamp(-1.0, n as f32) as i32
    };
    let (px0, px1) = range(q.y);
    let (py0, py1) = range(q.z);
    if !(px0.is_finite() && px1.is_finite() && py0.is_finite() && py1.is_finite()) {
        return whole;
    }
    Some([
        to_index(px0, w, false),
        to_index(px1, w, true),
        to_index(py0, h, false),
        to_index(py1, h, true),
    ])
}

/// `(v + 0.5) as u8` for `v` in [0, 255], by float bit tricks that vectorise
/// (the saturating cast does not): adding 2^23 leaves round-to-even(x) in the low
/// mantissa byte, and one less where that rounded up.
#[inline(always)]
fn to_byte(v: f32) -> u8 {
    const BIG: f32 = 8_388_608.0; // 2^23: from here on floats are whole numbers
    let x = v + 0.5;
    let y = x + BIG;
    (y.to_bits() - ((y - BIG > x) as u32)) as u8
}

/// Sky colour (0–255 floats) for a ray whose unit direction has world z `dz`.
pub fn sky_colour(dz: f32) -> Vector {
    let (h, z) = (rgb(SKY_HORIZON), rgb(SKY_ZENITH));
    h + (z - h) * dz.clamp(0.0, 1.0)
}

const fn rgb(c: [u8; 3]) -> Vector {
    Vector::new(c[0] as f32, c[1] as f32, c[2] as f32)
}

/// The class code's colour, for callers that colour maps like the camera does.
pub fn ground_colour(class: SurfaceClass) -> [u8; 3] {
    GROUND_COLOURS[class as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn to_byte_rounds_half_up_like_the_cast() {
        // Every tie k + 0.5, its neighbours one ulp either side, and a fine sweep.
        let mut vs: Vec<f32> = (0..=1_000_000).map(|i| i as f32 * 255e-6).collect();
        for k in 0..255 {
            let tie = k as f32 + 0.5;
            vs.extend([tie, tie.next_down(), tie.next_up()]);
        }
        vs.extend([0.0, 255.0, 254.999_98]);
        for v in vs {
            assert_eq!(to_byte(v), (v + 0.5) as u8, "v = {v}");
        }
    }
}
