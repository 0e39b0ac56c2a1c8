//! The ROS34PW2 Rosenbrock-W method (Rang and Angermann 2005, table 4.1 there), shared by the
//! orifice chambers' stiff step and continuous mode's closed loop
//! (`pneubench-sim`): `gamma`, the stage couplings `a_ij` and `gamma_ij` (stage `i` solves
//! `(I - h gamma J) k_i = h f(y + sum a_ij k_j) + h J sum gamma_ij k_j`), the weights `b` of
//! the order-3 solution and `b2` of the embedded order-2 one, and the continuous extension.
//! The digits are the published ones (17 significant), as printed. Order 3 for any Jacobian
//! approximation (a W-method), L-stable, stiffly accurate (`a_4j` and `b` close the last
//! stage on the solution).
#![allow(clippy::excessive_precision)]

/// `gamma`, the diagonal of the stage matrices.
pub const GAMMA: f64 = 4.358_665_215_084_59e-1;
/// `a_21`.
pub const A21: f64 = 8.717_330_430_169_180_1e-1;
/// `a_31`.
pub const A31: f64 = 8.445_706_001_536_942_3e-1;
/// `a_32`.
pub const A32: f64 = -1.129_906_423_648_418_5e-1;
// a_41 = a_42 = 0, a_43 = 1 (stiffly accurate).
/// `gamma_21`.
pub const G21: f64 = -8.717_330_430_169_180_1e-1;
/// `gamma_31`.
pub const G31: f64 = -9.033_805_701_304_408_2e-1;
/// `gamma_32`.
pub const G32: f64 = 5.418_067_238_809_532_6e-2;
/// `gamma_41`.
pub const G41: f64 = 2.421_238_070_609_534_6e-1;
/// `gamma_42`.
pub const G42: f64 = -1.223_250_583_904_514_7;
/// `gamma_43`.
pub const G43: f64 = 5.452_602_553_351_021_4e-1;
/// Stage times `c_i = sum_j a_ij`.
pub const C: [f64; 4] = [0.0, A21, A31 + A32, 1.0];
/// The weights `b` of the order-3 solution.
pub const B: [f64; 4] = [
    2.421_238_070_609_534_6e-1,
    -1.223_250_583_904_514_7,
    1.545_260_255_335_102,
    4.358_665_215_084_59e-1,
];
/// The weights `b2` of the embedded order-2 solution.
pub const B2: [f64; 4] = [
    3.781_090_314_581_936_9e-1,
    -9.604_229_221_242_317_8e-2,
    0.5,
    2.179_332_607_542_295e-1,
];
/// The continuous extension: `y(t + theta h) = y + sum_i (sum_j BI[i][j] theta^(j+1)) k_i`
/// (the coefficients of PETSc's `TSROSWRA34PW2`, `src/ts/impls/rosw/rosw.c`; at
/// `theta = 1` each row sums to `b_i`). Built from the stages, it is stiffly aware: across
/// a step far longer than a fast mode's time constant it follows the damped stages, where
/// a Hermite cubic through the end slopes would overshoot.
pub const BI: [[f64; 3]; 4] = [
    [
        1.056_429_845_579_409_4,
        -1.386_488_269_975_957_3,
        0.572_182_231_457_501_6,
    ],
    [
        2.296_429_974_281_067,
        -8.262_611_700_275_677,
        4.742_931_142_090_097,
    ],
    [
        -1.307_599_564_525_376,
        7.250_979_895_056_055,
        -4.398_120_075_195_578,
    ],
    [
        -1.045_260_255_335_102,
        2.398_120_075_195_581,
        -0.916_993_298_352_019_9,
    ],
];

/// `a_ij` as a matrix (row `i`, the stages it draws on).
pub const A: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [A21, 0.0, 0.0],
    [A31, A32, 0.0],
    [0.0, 0.0, 1.0],
];
/// `gamma_ij` as a matrix.
pub const G: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [G21, 0.0, 0.0],
    [G31, G32, 0.0],
    [G41, G42, G43],
];
