//! OpenSim's smooth segmented curves (Millard et al. 2013, J Biomech Eng 135:021005): each curve
//! is a chain of quintic Bézier "corners" built from end points, end slopes and a curviness, and
//! is extrapolated linearly outside its domain. The shapes are built as OpenSim 4.6's
//! `SmoothSegmentedFunctionFactory` builds them (checked against OpenSim 4.6 itself in
//! tests/opensim.rs); evaluation solves x(u) = x for the Bézier parameter u by Newton's method to
//! machine precision, where OpenSim stops at 100·ε.

/// A curve made of quintic Bézier sections, linear outside [x_start, x_end].
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentedCurve {
    /// Control-point abscissae of each section.
    x: Vec<[f64; 6]>,
    /// Control-point ordinates of each section.
    y: Vec<[f64; 6]>,
    /// Each section's x(u) and y(u) in powers of u (for Horner's rule), and x at 16 equal steps
    /// of u (Newton's method starts from the table's interpolation).
    fast: Vec<FastSection>,
    /// (x, y, dy/dx) at the left end of the domain.
    start: (f64, f64, f64),
    /// (x, y, dy/dx) at the right end of the domain.
    end: (f64, f64, f64),
}

const TABLE_STEPS: usize = 16;

#[derive(Debug, Clone, PartialEq)]
struct FastSection {
    x: [f64; 6],
    y: [f64; 6],
    table: [f64; TABLE_STEPS + 1],
}

/// The power-basis coefficients c_k of a quintic Bézier, B(u) = Σ c_k u^k.
fn power_basis(p: &[f64; 6]) -> [f64; 6] {
    [
        p[0],
        5.0 * (p[1] - p[0]),
        10.0 * (p[2] - 2.0 * p[1] + p[0]),
        10.0 * (p[3] - 3.0 * p[2] + 3.0 * p[1] - p[0]),
        5.0 * (p[4] - 4.0 * p[3] + 6.0 * p[2] - 4.0 * p[1] + p[0]),
        p[5] - 5.0 * p[4] + 10.0 * p[3] - 10.0 * p[2] + 5.0 * p[1] - p[0],
    ]
}

/// (B(u), dB/du) by Horner's rule from power-basis coefficients.
fn horner(c: &[f64; 6], u: f64) -> (f64, f64) {
    let value = c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * c[5]))));
    let slope = c[1] + u * (2.0 * c[2] + u * (3.0 * c[3] + u * (4.0 * c[4] + u * 5.0 * c[5])));
    (value, slope)
}

impl FastSection {
    fn new(x: &[f64; 6], y: &[f64; 6]) -> FastSection {
        let mut table = [0.0; TABLE_STEPS + 1];
        for (j, t) in table.iter_mut().enumerate() {
            *t = bezier(x, j as f64 / TABLE_STEPS as f64).0;
        }
        FastSection {
            x: power_basis(x),
            y: power_basis(y),
            table,
        }
    }

    /// The u where x(u) = `at` (x increasing or decreasing along the section): Newton's method
    /// from the table's interpolation, kept in the table's bracket.
    fn parameter(&self, at: f64) -> f64 {
        let t = &self.table;
        let increasing = t[TABLE_STEPS] >= t[0];
        let below = |v: f64| if increasing { v <= at } else { v >= at };
        // The table interval holding `at`.
        let j = (1..TABLE_STEPS).take_while(|&j| below(t[j])).count();
        let (x0, x1) = (t[j], t[j + 1]);
        let step = 1.0 / TABLE_STEPS as f64;
        let (mut low, mut high) = (j as f64 * step, (j + 1) as f64 * step);
        let mut u = if x1 != x0 {
            low + step * ((at - x0) / (x1 - x0)).clamp(0.0, 1.0)
        } else {
            0.5 * (low + high)
        };
        let tolerance = 4.0 * f64::EPSILON * at.abs().max(t[0].abs()).max(t[TABLE_STEPS].abs());
        for _ in 0..60 {
            let (value, slope) = horner(&self.x, u);
            let error = value - at;
            if error.abs() <= tolerance {
                break;
            }
            if (error < 0.0) == increasing {
                low = u;
            } else {
                high = u;
            }
            let newton = u - error / slope;
            u = if slope != 0.0 && newton > low && newton < high {
                newton
            } else {
                0.5 * (low + high)
            };
            if high - low <= f64::EPSILON {
                break;
            }
        }
        u
    }
}

/// OpenSim's curviness in [0, 1] mapped to the control-point fraction used by the corners.
fn scaled_curviness(curviness: f64) -> f64 {
    0.1 + 0.8 * curviness
}

type Corner = ([f64; 6], [f64; 6]);

/// The six control points of a "C"-shaped corner from (x0, y0) with slope dydx0 to (x1, y1)
/// with slope dydx1: the two end tangents meet at a corner point, and the inner control points
/// sit a fraction `c` (the scaled curviness) of the way from each end towards it.
fn corner(
    (x0, y0, dydx0): (f64, f64, f64),
    (x1, y1, dydx1): (f64, f64, f64),
    c: f64,
) -> Result<Corner, String> {
    let x_corner = if (dydx0 - dydx1).abs() > f64::EPSILON.sqrt() {
        (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    } else {
        0.5 * (x1 + x0)
    };
    let y_corner = (x_corner - x1) * dydx1 + y1;
    // The corner must lie closer to each end than the ends are to each other, or the section
    // would be S-shaped rather than C-shaped.
    let to_start = (x_corner - x0).powi(2) + (y_corner - y0).powi(2);
    let to_end = (x_corner - x1).powi(2) + (y_corner - y1).powi(2);
    let between = (x1 - x0).powi(2) + (y1 - y0).powi(2);
    if !(between > to_start && between > to_end) {
        return Err(format!(
            "the section from ({x0}, {y0}) with slope {dydx0} to ({x1}, {y1}) with slope {dydx1} \
             is not a C-shaped corner"
        ));
    }
    let x0_mid = x0 + c * (x_corner - x0);
    let y0_mid = y0 + c * (y_corner - y0);
    let x1_mid = x1 + c * (x_corner - x1);
    let y1_mid = y1 + c * (y_corner - y1);
    Ok((
        [x0, x0_mid, x0_mid, x1_mid, x1_mid, x1],
        [y0, y0_mid, y0_mid, y1_mid, y1_mid, y1],
    ))
}

/// B(u) and dB/du of a quintic Bézier with control points p.
fn bezier(p: &[f64; 6], u: f64) -> (f64, f64) {
    let v = 1.0 - u;
    let (u2, v2) = (u * u, v * v);
    let (u3, v3) = (u2 * u, v2 * v);
    let (u4, v4) = (u3 * u, v3 * v);
    let value = v4 * v * p[0]
        + 5.0 * v4 * u * p[1]
        + 10.0 * v3 * u2 * p[2]
        + 10.0 * v2 * u3 * p[3]
        + 5.0 * v * u4 * p[4]
        + u4 * u * p[5];
    let slope = 5.0
        * (v4 * (p[1] - p[0])
            + 4.0 * v3 * u * (p[2] - p[1])
            + 6.0 * v2 * u2 * (p[3] - p[2])
            + 4.0 * v * u3 * (p[4] - p[3])
            + u4 * (p[5] - p[4]));
    (value, slope)
}

impl SegmentedCurve {
    /// A curve through `corners` (each from the previous one's end), with the given end slopes.
    fn new(corners: Vec<Corner>) -> SegmentedCurve {
        let first = &corners[0];
        let last = &corners[corners.len() - 1];
        let slope = |x: &[f64; 6], y: &[f64; 6], u: f64| bezier(y, u).1 / bezier(x, u).1;
        let start = (first.0[0], first.1[0], slope(&first.0, &first.1, 0.0));
        let end = (last.0[5], last.1[5], slope(&last.0, &last.1, 1.0));
        let (x, y): (Vec<[f64; 6]>, Vec<[f64; 6]>) = corners.into_iter().unzip();
        let fast = x
            .iter()
            .zip(&y)
            .map(|(x, y)| FastSection::new(x, y))
            .collect();
        SegmentedCurve {
            x,
            y,
            fast,
            start,
            end,
        }
    }

    /// The same curve with x and y exchanged (its inverse; the curve must be monotonic).
    fn inverse(&self) -> SegmentedCurve {
        let flip = |(x, y, s): (f64, f64, f64)| (y, x, 1.0 / s);
        SegmentedCurve {
            x: self.y.clone(),
            y: self.x.clone(),
            fast: self
                .y
                .iter()
                .zip(&self.x)
                .map(|(x, y)| FastSection::new(x, y))
                .collect(),
            start: flip(self.start),
            end: flip(self.end),
        }
    }

    /// The domain [x_start, x_end] over which the curve is Bézier (linear outside).
    pub fn domain(&self) -> (f64, f64) {
        (self.start.0, self.end.0)
    }

    /// (y, dy/dx) at x.
    pub fn value_and_slope(&self, x: f64) -> (f64, f64) {
        let (x_start, y_start, slope_start) = self.start;
        let (x_end, y_end, slope_end) = self.end;
        if x <= x_start {
            return (y_start + slope_start * (x - x_start), slope_start);
        }
        if x >= x_end {
            return (y_end + slope_end * (x - x_end), slope_end);
        }
        let k = self
            .x
            .iter()
            .position(|p| x <= p[5])
            .unwrap_or(self.x.len() - 1);
        let section = &self.fast[k];
        let u = section.parameter(x);
        let (y, dy_du) = horner(&section.y, u);
        let dx_du = horner(&section.x, u).1;
        (y, dy_du / dx_du)
    }

    /// y at x.
    pub fn value(&self, x: f64) -> f64 {
        self.value_and_slope(x).0
    }
}

/// Shape parameters of OpenSim's Millard2012EquilibriumMuscle curves, with OpenSim 4.6's
/// property names and defaults. The optional fibre and tendon properties are `None` when the
/// model leaves them out; OpenSim then computes them from the strains (see [`Self::in_use`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MillardShape {
    /// ActiveForceLengthCurve `min_norm_active_fiber_length` (0.4441).
    pub min_norm_active_fiber_length: f64,
    /// ActiveForceLengthCurve `transition_norm_fiber_length` (0.73).
    pub transition_norm_fiber_length: f64,
    /// ActiveForceLengthCurve `max_norm_active_fiber_length` (1.8123).
    pub max_norm_active_fiber_length: f64,
    /// ActiveForceLengthCurve `shallow_ascending_slope` (0.8616).
    pub shallow_ascending_slope: f64,
    /// ActiveForceLengthCurve `minimum_value` (0.1; OpenSim sets 0 for the damped or the
    /// rigid-tendon muscle).
    pub minimum_value: f64,
    /// ForceVelocityCurve `concentric_slope_at_vmax` (0).
    pub concentric_slope_at_vmax: f64,
    /// ForceVelocityCurve `concentric_slope_near_vmax` (0.25).
    pub concentric_slope_near_vmax: f64,
    /// ForceVelocityCurve `isometric_slope` (5).
    pub isometric_slope: f64,
    /// ForceVelocityCurve `eccentric_slope_at_vmax` (0).
    pub eccentric_slope_at_vmax: f64,
    /// ForceVelocityCurve `eccentric_slope_near_vmax` (0.15).
    pub eccentric_slope_near_vmax: f64,
    /// ForceVelocityCurve `max_eccentric_velocity_force_multiplier` (1.4).
    pub max_eccentric_velocity_force_multiplier: f64,
    /// ForceVelocityCurve `concentric_curviness` (0.6).
    pub concentric_curviness: f64,
    /// ForceVelocityCurve `eccentric_curviness` (0.9).
    pub eccentric_curviness: f64,
    /// FiberForceLengthCurve `strain_at_zero_force` (0).
    pub fiber_strain_at_zero_force: f64,
    /// FiberForceLengthCurve `strain_at_one_norm_force` (0.7).
    pub fiber_strain_at_one_norm_force: f64,
    /// FiberForceLengthCurve `stiffness_at_low_force` (computed: 0.2).
    pub fiber_stiffness_at_low_force: Option<f64>,
    /// FiberForceLengthCurve `stiffness_at_one_norm_force` (computed: 2/(e₁ − e₀)).
    pub fiber_stiffness_at_one_norm_force: Option<f64>,
    /// FiberForceLengthCurve `curviness` (computed: 0.75).
    pub fiber_curviness: Option<f64>,
    /// TendonForceLengthCurve `strain_at_one_norm_force` (0.049).
    pub tendon_strain_at_one_norm_force: f64,
    /// TendonForceLengthCurve `stiffness_at_one_norm_force` (computed: 1.375/e₀).
    pub tendon_stiffness_at_one_norm_force: Option<f64>,
    /// TendonForceLengthCurve `norm_force_at_toe_end` (computed: 2/3).
    pub tendon_norm_force_at_toe_end: Option<f64>,
    /// TendonForceLengthCurve `curviness` (computed: 0.5).
    pub tendon_curviness: Option<f64>,
}

impl Default for MillardShape {
    fn default() -> Self {
        MillardShape {
            min_norm_active_fiber_length: 0.4441,
            transition_norm_fiber_length: 0.73,
            max_norm_active_fiber_length: 1.8123,
            shallow_ascending_slope: 0.8616,
            minimum_value: 0.1,
            concentric_slope_at_vmax: 0.0,
            concentric_slope_near_vmax: 0.25,
            isometric_slope: 5.0,
            eccentric_slope_at_vmax: 0.0,
            eccentric_slope_near_vmax: 0.15,
            max_eccentric_velocity_force_multiplier: 1.4,
            concentric_curviness: 0.6,
            eccentric_curviness: 0.9,
            fiber_strain_at_zero_force: 0.0,
            fiber_strain_at_one_norm_force: 0.7,
            fiber_stiffness_at_low_force: None,
            fiber_stiffness_at_one_norm_force: None,
            fiber_curviness: None,
            tendon_strain_at_one_norm_force: 0.049,
            tendon_stiffness_at_one_norm_force: None,
            tendon_norm_force_at_toe_end: None,
            tendon_curviness: None,
        }
    }
}

/// The fibre and tendon parameters OpenSim uses, with the optional ones filled in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MillardInUse {
    /// k_low of the fibre force–length curve.
    pub fiber_stiffness_at_low_force: f64,
    /// k_iso of the fibre force–length curve.
    pub fiber_stiffness_at_one_norm_force: f64,
    /// Curviness of the fibre force–length curve.
    pub fiber_curviness: f64,
    /// k_iso of the tendon force–length curve.
    pub tendon_stiffness_at_one_norm_force: f64,
    /// Normalised force where the tendon's toe region ends.
    pub tendon_norm_force_at_toe_end: f64,
    /// Curviness of the tendon force–length curve.
    pub tendon_curviness: f64,
}

impl MillardShape {
    /// The optional parameters as OpenSim 4.6 fills them: its fibre curve takes k_low = 0.2,
    /// k_iso = 2/(e₁ − e₀) and curviness 0.75 unless all three are given; its tendon curve
    /// k_iso = 1.375/e₀, toe-end force 2/3 and curviness 0.5 unless all three are given
    /// (read off OpenSim 4.6's `get…InUse()`; tests/opensim.rs).
    pub fn in_use(&self) -> MillardInUse {
        let fiber_strain = self.fiber_strain_at_one_norm_force - self.fiber_strain_at_zero_force;
        let (fiber_low, fiber_iso, fiber_curviness) = match (
            self.fiber_stiffness_at_low_force,
            self.fiber_stiffness_at_one_norm_force,
            self.fiber_curviness,
        ) {
            (Some(low), Some(iso), Some(c)) => (low, iso, c),
            _ => (0.2, 2.0 / fiber_strain, 0.75),
        };
        let (tendon_iso, toe, tendon_curviness) = match (
            self.tendon_stiffness_at_one_norm_force,
            self.tendon_norm_force_at_toe_end,
            self.tendon_curviness,
        ) {
            (Some(k), Some(f), Some(c)) => (k, f, c),
            _ => (1.375 / self.tendon_strain_at_one_norm_force, 2.0 / 3.0, 0.5),
        };
        MillardInUse {
            fiber_stiffness_at_low_force: fiber_low,
            fiber_stiffness_at_one_norm_force: fiber_iso,
            fiber_curviness,
            tendon_stiffness_at_one_norm_force: tendon_iso,
            tendon_norm_force_at_toe_end: toe,
            tendon_curviness,
        }
    }

    /// Every parameter with its subject-file key (OpenSim's property name; the fibre and tendon
    /// curves' prefixed `fiber_` and `tendon_`), the optional ones None when not given.
    pub fn entries(&self) -> [(&'static str, Option<f64>); 22] {
        [
            (
                "min_norm_active_fiber_length",
                Some(self.min_norm_active_fiber_length),
            ),
            (
                "transition_norm_fiber_length",
                Some(self.transition_norm_fiber_length),
            ),
            (
                "max_norm_active_fiber_length",
                Some(self.max_norm_active_fiber_length),
            ),
            (
                "shallow_ascending_slope",
                Some(self.shallow_ascending_slope),
            ),
            ("minimum_value", Some(self.minimum_value)),
            (
                "concentric_slope_at_vmax",
                Some(self.concentric_slope_at_vmax),
            ),
            (
                "concentric_slope_near_vmax",
                Some(self.concentric_slope_near_vmax),
            ),
            ("isometric_slope", Some(self.isometric_slope)),
            (
                "eccentric_slope_at_vmax",
                Some(self.eccentric_slope_at_vmax),
            ),
            (
                "eccentric_slope_near_vmax",
                Some(self.eccentric_slope_near_vmax),
            ),
            (
                "max_eccentric_velocity_force_multiplier",
                Some(self.max_eccentric_velocity_force_multiplier),
            ),
            ("concentric_curviness", Some(self.concentric_curviness)),
            ("eccentric_curviness", Some(self.eccentric_curviness)),
            (
                "fiber_strain_at_zero_force",
                Some(self.fiber_strain_at_zero_force),
            ),
            (
                "fiber_strain_at_one_norm_force",
                Some(self.fiber_strain_at_one_norm_force),
            ),
            (
                "fiber_stiffness_at_low_force",
                self.fiber_stiffness_at_low_force,
            ),
            (
                "fiber_stiffness_at_one_norm_force",
                self.fiber_stiffness_at_one_norm_force,
            ),
            ("fiber_curviness", self.fiber_curviness),
            (
                "tendon_strain_at_one_norm_force",
                Some(self.tendon_strain_at_one_norm_force),
            ),
            (
                "tendon_stiffness_at_one_norm_force",
                self.tendon_stiffness_at_one_norm_force,
            ),
            (
                "tendon_norm_force_at_toe_end",
                self.tendon_norm_force_at_toe_end,
            ),
            ("tendon_curviness", self.tendon_curviness),
        ]
    }

    /// The curves as OpenSim 4.6's Millard2012EquilibriumMuscle uses them. For the damped model
    /// (fibre damping ≥ 0.001) and for a rigid tendon, OpenSim sets the active curve's minimum
    /// value and the force–velocity slopes at ±v_max to 0; the classic undamped elastic model
    /// raises the minimum value to at least 0.1 and the slopes at v_max to at least half the
    /// slopes near v_max (its `extendFinalizeFromProperties`).
    pub fn as_opensim_uses(&self, damped_or_rigid: bool) -> MillardShape {
        let mut shape = *self;
        if damped_or_rigid {
            shape.minimum_value = 0.0;
            shape.concentric_slope_at_vmax = shape.concentric_slope_at_vmax.min(0.0);
            shape.eccentric_slope_at_vmax = shape.eccentric_slope_at_vmax.min(0.0);
        } else {
            shape.minimum_value = shape.minimum_value.max(0.1);
            shape.concentric_slope_at_vmax = shape
                .concentric_slope_at_vmax
                .max(0.5 * shape.concentric_slope_near_vmax);
            shape.eccentric_slope_at_vmax = shape
                .eccentric_slope_at_vmax
                .max(0.5 * shape.eccentric_slope_near_vmax);
        }
        shape
    }
}

/// The built Millard curves of one shape.
#[derive(Debug, Clone, PartialEq)]
pub struct MillardCurves {
    /// The shape the curves were built from.
    pub shape: MillardShape,
    /// f_L(l̃).
    pub active_force_length: SegmentedCurve,
    /// f_V(ṽ), ṽ = v/(v_max·l_opt), lengthening positive.
    pub force_velocity: SegmentedCurve,
    /// ṽ(f_V), with end slopes half the slopes near v_max, as OpenSim builds it for the fibre
    /// velocity of the elastic tendon.
    pub force_velocity_inverse: SegmentedCurve,
    /// f_P(l̃).
    pub fiber_force_length: SegmentedCurve,
    /// f_T(l_T/l_TS).
    pub tendon_force_length: SegmentedCurve,
}

fn require(ok: bool, message: impl FnOnce() -> String) -> Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(message())
    }
}

/// OpenSim's fibre active force–length curve: five corners through the minimum length x0,
/// the transition length x1, the optimum x2 = 1 and the maximum length x3.
fn active_force_length(s: &MillardShape) -> Result<SegmentedCurve, String> {
    let (x0, x1, x2, x3) = (
        s.min_norm_active_fiber_length,
        s.transition_norm_fiber_length,
        1.0,
        s.max_norm_active_fiber_length,
    );
    let (ylow, dydx) = (s.minimum_value, s.shallow_ascending_slope);
    let root_eps = f64::EPSILON.sqrt();
    require(
        x0 >= 0.0 && x1 > x0 + root_eps && x2 > x1 + root_eps && x3 > x2 + root_eps,
        || {
            format!("the active force–length lengths must satisfy 0 ≤ min_norm_active_fiber_length ({x0}) < transition_norm_fiber_length ({x1}) < 1 < max_norm_active_fiber_length ({x3})")
        },
    )?;
    require(ylow >= 0.0, || {
        format!("minimum_value = {ylow} must be at least 0")
    })?;
    require(dydx >= 0.0 && dydx < (1.0 - ylow) / (x2 - x1), || {
        format!(
            "shallow_ascending_slope = {dydx} must lie in [0, {})",
            (1.0 - ylow) / (x2 - x1)
        )
    })?;
    // OpenSim builds this curve with curviness 1.
    let c = scaled_curviness(1.0);
    let x_delta = 0.05 * x2;
    let xs = x2 - x_delta;
    let y1 = 1.0 - dydx * (xs - x1);
    let dydx01 = 1.25 * y1 / (x1 - x0);
    let x01 = x0 + 0.5 * (x1 - x0);
    let y01 = 0.5 * y1;
    let x1s = x1 + 0.5 * (xs - x1);
    let y1s = y1 + 0.5 * (1.0 - y1);
    let x23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta));
    let y23 = 0.5;
    let dydx23 = -1.0 / ((x3 - x_delta) - (x2 + x_delta));
    Ok(SegmentedCurve::new(vec![
        corner((x0, ylow, 0.0), (x01, y01, dydx01), c)?,
        corner((x01, y01, dydx01), (x1s, y1s, dydx), c)?,
        corner((x1s, y1s, dydx), (x2, 1.0, 0.0), c)?,
        corner((x2, 1.0, 0.0), (x23, y23, dydx23), c)?,
        corner((x23, y23, dydx23), (x3, ylow, 0.0), c)?,
    ]))
}

/// The four corners of OpenSim's force–velocity curve, through (−1, 0), (−0.9, ·), (0, 1),
/// (0.9, ·) and (1, F_ecc).
fn force_velocity_corners(
    s: &MillardShape,
    slope_at_concentric_vmax: f64,
    slope_at_eccentric_vmax: f64,
) -> Result<Vec<Corner>, String> {
    let fmax_e = s.max_eccentric_velocity_force_multiplier;
    let (d_c, d_near_c, d_iso) = (
        slope_at_concentric_vmax,
        s.concentric_slope_near_vmax,
        s.isometric_slope,
    );
    let (d_e, d_near_e) = (slope_at_eccentric_vmax, s.eccentric_slope_near_vmax);
    require(fmax_e > 1.0, || {
        format!("max_eccentric_velocity_force_multiplier = {fmax_e} must exceed 1")
    })?;
    require((0.0..1.0).contains(&d_c), || {
        format!("concentric_slope_at_vmax = {d_c} must lie in [0, 1)")
    })?;
    require(d_near_c > d_c && d_near_c <= 1.0, || {
        format!("concentric_slope_near_vmax = {d_near_c} must lie in (concentric_slope_at_vmax, 1]")
    })?;
    require(d_iso > 1.0, || {
        format!("isometric_slope = {d_iso} must exceed 1")
    })?;
    require(d_e >= 0.0 && d_e < fmax_e - 1.0, || {
        format!(
            "eccentric_slope_at_vmax = {d_e} must lie in [0, {})",
            fmax_e - 1.0
        )
    })?;
    require(d_near_e >= d_e && d_near_e < fmax_e - 1.0, || {
        format!(
            "eccentric_slope_near_vmax = {d_near_e} must lie in [eccentric_slope_at_vmax, {})",
            fmax_e - 1.0
        )
    })?;
    for (name, value) in [
        ("concentric_curviness", s.concentric_curviness),
        ("eccentric_curviness", s.eccentric_curviness),
    ] {
        require((0.0..=1.0).contains(&value), || {
            format!("{name} = {value} must lie in [0, 1]")
        })?;
    }
    let c_c = scaled_curviness(s.concentric_curviness);
    let c_e = scaled_curviness(s.eccentric_curviness);
    let near_c = (-0.9, 0.5 * (d_near_c + d_c) * 0.1, d_near_c);
    let near_e = (0.9, fmax_e - 0.5 * (d_near_e + d_e) * 0.1, d_near_e);
    Ok(vec![
        corner((-1.0, 0.0, d_c), near_c, c_c)?,
        corner(near_c, (0.0, 1.0, d_iso), c_c)?,
        corner((0.0, 1.0, d_iso), near_e, c_e)?,
        corner(near_e, (1.0, fmax_e, d_e), c_e)?,
    ])
}

/// OpenSim's fibre force–length curve: zero up to 1 + e₀, a foot of slope k_low, then rising to
/// one at 1 + e₁ with slope k_iso.
fn fiber_force_length(s: &MillardShape, u: &MillardInUse) -> Result<SegmentedCurve, String> {
    let (e_zero, e_iso) = (
        s.fiber_strain_at_zero_force,
        s.fiber_strain_at_one_norm_force,
    );
    let (k_low, k_iso) = (
        u.fiber_stiffness_at_low_force,
        u.fiber_stiffness_at_one_norm_force,
    );
    require(e_iso > e_zero, || {
        format!(
            "fiber strain_at_one_norm_force = {e_iso} must exceed strain_at_zero_force = {e_zero}"
        )
    })?;
    require(k_iso > 1.0 / (e_iso - e_zero), || {
        format!(
            "fiber stiffness_at_one_norm_force = {k_iso} must exceed 1/(e₁ − e₀) = {}",
            1.0 / (e_iso - e_zero)
        )
    })?;
    require(k_low > 0.0 && k_low < 1.0 / (e_iso - e_zero), || {
        format!(
            "fiber stiffness_at_low_force = {k_low} must lie in (0, {})",
            1.0 / (e_iso - e_zero)
        )
    })?;
    require((0.0..=1.0).contains(&u.fiber_curviness), || {
        format!("fiber curviness = {} must lie in [0, 1]", u.fiber_curviness)
    })?;
    let c = scaled_curviness(u.fiber_curviness);
    let (x_zero, x_iso) = (1.0 + e_zero, 1.0 + e_iso);
    let delta = (0.1 / k_iso).min(0.1 * (x_iso - x_zero));
    let x_low = x_zero + delta;
    let x_foot = x_zero + 0.5 * (x_low - x_zero);
    let y_low = k_low * (x_low - x_foot);
    Ok(SegmentedCurve::new(vec![
        corner((x_zero, 0.0, 0.0), (x_low, y_low, k_low), c)?,
        corner((x_low, y_low, k_low), (x_iso, 1.0, k_iso), c)?,
    ]))
}

/// OpenSim's tendon force–length curve: zero at the slack length, a toe region up to the toe-end
/// force, then linear with slope k_iso through one at strain e₀.
fn tendon_force_length(s: &MillardShape, u: &MillardInUse) -> Result<SegmentedCurve, String> {
    let e_iso = s.tendon_strain_at_one_norm_force;
    let (k_iso, f_toe) = (
        u.tendon_stiffness_at_one_norm_force,
        u.tendon_norm_force_at_toe_end,
    );
    require(e_iso > 0.0, || {
        format!("tendon strain_at_one_norm_force = {e_iso} must be positive")
    })?;
    require(f_toe > 0.0 && f_toe < 1.0, || {
        format!("tendon norm_force_at_toe_end = {f_toe} must lie in (0, 1)")
    })?;
    require(k_iso > 1.0 / e_iso, || {
        format!(
            "tendon stiffness_at_one_norm_force = {k_iso} must exceed 1/e₀ = {}",
            1.0 / e_iso
        )
    })?;
    require((0.0..=1.0).contains(&u.tendon_curviness), || {
        format!(
            "tendon curviness = {} must lie in [0, 1]",
            u.tendon_curviness
        )
    })?;
    let c = scaled_curviness(u.tendon_curviness);
    let x_iso = 1.0 + e_iso;
    let x_toe = (f_toe - 1.0) / k_iso + x_iso;
    // The toe's tangent meets the x axis right of the slack length, which bounds the curvature.
    let x_foot = 1.0 + (x_toe - 1.0) / 10.0;
    let y_toe_mid = 0.5 * f_toe;
    let x_toe_mid = (y_toe_mid - 1.0) / k_iso + x_iso;
    let dydx_toe_mid = y_toe_mid / (x_toe_mid - x_foot);
    let x_toe_ctrl = x_foot + 0.5 * (x_toe_mid - x_foot);
    let y_toe_ctrl = dydx_toe_mid * (x_toe_ctrl - x_foot);
    Ok(SegmentedCurve::new(vec![
        corner((1.0, 0.0, 0.0), (x_toe_ctrl, y_toe_ctrl, dydx_toe_mid), c)?,
        corner(
            (x_toe_ctrl, y_toe_ctrl, dydx_toe_mid),
            (x_toe, f_toe, k_iso),
            c,
        )?,
    ]))
}

impl MillardCurves {
    /// The curves of a shape (taken as given: apply [`MillardShape::as_opensim_uses`] first to
    /// get what OpenSim evaluates), or a message naming the parameter OpenSim would reject.
    pub fn new(shape: MillardShape) -> Result<MillardCurves, String> {
        let in_use = shape.in_use();
        let force_velocity = SegmentedCurve::new(force_velocity_corners(
            &shape,
            shape.concentric_slope_at_vmax,
            shape.eccentric_slope_at_vmax,
        )?);
        // OpenSim's inverse curve is built from the force–velocity parameters with end slopes
        // half the slopes near v_max, so that it stays invertible.
        let force_velocity_inverse = SegmentedCurve::new(force_velocity_corners(
            &shape,
            0.5 * shape.concentric_slope_near_vmax,
            0.5 * shape.eccentric_slope_near_vmax,
        )?)
        .inverse();
        Ok(MillardCurves {
            shape,
            active_force_length: active_force_length(&shape)?,
            force_velocity,
            force_velocity_inverse,
            fiber_force_length: fiber_force_length(&shape, &in_use)?,
            tendon_force_length: tendon_force_length(&shape, &in_use)?,
        })
    }
}
