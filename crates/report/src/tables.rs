//! The project's result tables (issue 5 item 5) and the speed-versus-accuracy table, declared
//! once each: field name = column name, with its unit and meaning. The data dictionary
//! `reports/data/README.md` is generated from these declarations ([`crate::data_dictionary`]).
//!
//! Units: Y = 1 (stresses, and energies in Y V_p), V_p = 1, lengths in V_p^(1/3); stresses are
//! compression positive. Labels shared by every table: `study` (study name in `studies/`),
//! `shape` (`tetrahedron`, `cube`, `octahedral`, `sphere`), `s` (octahedral-family shape
//! parameter, null for other shapes), `cell` (`variable` or `fixed-shape`), `n` (grains),
//! `seed` (the ChaCha seed of the initial state); they are declared once, in
//! [`declare_table!`](crate::declare_table)'s `..realization` columns.

use crate::table::TableSpec;

crate::declare_table! {
    /// One row per packing (a jammed state at one external pressure).
    pub struct PackingRow => "packings",
        "one row per packing: a jammed state at one external pressure, with its observables",
        sorted by ["study", "shape", "s", "cell", "n", "seed", "p_ext"] {
        ..realization,
        p_ext: f64 ["Y"] "applied external pressure p_ext (compression positive)",
        phi: f64 ["1"] "packing fraction phi = N V_p / V at p_ext",
        phi_j: Option<f64> ["1"] "jamming threshold phi_J: intercept of phi against mean contact depth over the ladder's low pressures; null if not extrapolated",
        phi_j_err: Option<f64> ["1"] "standard error of the phi_J intercept from the linear fit",
        t_order: Option<f64> ["1"] "translational order T = (1/(r_max - r_min)) int |g(r) - 1| dr over [R_min, 4 R_min], R_min = minimum centroid separation of two touching grains; null for packings not analysed (analysis.at)",
        t_order_literal: Option<f64> ["1"] "T with the paper's literal R_min (half the minimum centroid separation)",
        t_order_random: Option<f64> ["1"] "random baseline of t_order: T of an ideal gas (N uniformly random points) at the same N, density, bins and normalisation, from Poisson pair counts in closed form; the statistical floor of t_order, falling as 1/sqrt(N t_bin_width)",
        t_bin_width: Option<f64> ["1"] "bin width of the histogram t_order integrates, in units of R_min (default 0.1; g(r) is normalised by N rho dV_k, N pairs per grain, so an ideal gas of N points reads (N-1)/N)",
        z: f64 ["1"] "mean contact number Z = 2 N_contacts / N, rattlers included",
        z_no_rattlers: f64 ["1"] "mean contact number over non-rattlers (grains with at least 4 contacts, repeated until stable)",
        z_ff: f64 ["1"] "face-face contact number Z_ff = 2 N_ff / N (theta_ff below the face-face threshold)",
        s2: Option<f64> ["1"] "nematic order S2 = lambda_max(Q), Q = (1/N) sum (3/2 u u - I/2), largest of the three sorted directors; null for shapes without cubic symmetry and for packings not analysed (analysis.at: jammed analyses only the packing at p_jam)",
        s2_prime: Option<f64> ["1"] "nematic order S2' = 2 lambda_max(Q') - 1, Q' = (1/N) sum u u (the paper's text)",
        s2_random: Option<f64> ["1"] "S2 of uniformly random orientations at the same N (baseline of the sorting)",
        tau_max: f64 ["Y"] "maximum shear stress: half the spread of the principal stresses of sym(sigma_int)",
        p_ratio: f64 ["1"] "p_int / p_ext, p_int = tr(sigma_int)/3",
        enthalpy: f64 ["Y V_p"] "generalized enthalpy H = U + p_ext V + tr(Sigma g)/2 at the end",
        iterations: u64 [""] "minimizer iterations of the run that produced this packing",
        status: String [""] "minimizer status: converged, iteration_cap, line_search_failure, non_finite or interrupted",
        code_fingerprint: String [""] "blake3 fingerprint of the crates the task ran",
        cache_key: String [""] "content-hash cache key of the task",
    }
}

crate::declare_table! {
    /// One row per step of a pressure ladder.
    pub struct LadderRow => "ladder",
        "one row per step of a pressure-reduction ladder (continuation from the previous packing)",
        sorted by ["study", "shape", "s", "cell", "n", "seed", "step"] {
        ..realization,
        step: u64 [""] "ladder step, 0 = the initial jam at the highest pressure",
        p_ext: f64 ["Y"] "external pressure of this step",
        phi: f64 ["1"] "packing fraction at this step",
        mean_depth: f64 ["V_p^(1/3)"] "mean contact depth <delta>, delta_ab = V_ab / |S_ab|",
        z: f64 ["1"] "mean contact number Z",
        p_ratio: f64 ["1"] "p_int / p_ext",
        in_fit: bool [""] "whether this step enters the phi_J extrapolation",
        iterations: u64 [""] "minimizer iterations of this step",
        status: String [""] "minimizer status",
        cache_key: String [""] "cache key of this step's task",
    }
}

crate::declare_table! {
    /// One row per pseudo-time step of a shear protocol.
    pub struct ShearRow => "shear_history",
        "one row per pseudo-time step of a shear protocol (oscillatory or ramp) from a jammed state (cell: the cell mode that state was jammed in)",
        sorted by ["study", "shape", "s", "cell", "n", "seed", "protocol", "step"] {
        ..realization,
        protocol: String [""] "oscillatory or ramp",
        step: u64 [""] "step index in pseudo-time order",
        t: f64 ["1"] "pseudo-time t (the stress-sequencing variable)",
        p_ext: f64 ["Y"] "external pressure held during the protocol",
        dtau_xy: f64 ["Y"] "applied shear-stress difference Delta tau_xy(t) = sigma_ext,xy(t) - sigma^0_ext,xy",
        tau_xy: f64 ["Y"] "applied shear stress sigma_ext,xy(t)",
        eps_xy: f64 ["1"] "shear strain eps_xy, eps = (h_0^-T g h_0^-1 - I)/2, h_0 the jammed cell",
        eps_v: f64 ["1"] "volumetric strain eps_V = det(h)/det(h_0) - 1",
        sigma_int_xy: f64 ["Y"] "measured internal shear stress sym(sigma_int)_xy",
        phi: f64 ["1"] "packing fraction",
        z_ff: f64 ["1"] "face-face contact number Z_ff",
        s2: Option<f64> ["1"] "nematic order S2 (cubic grains); null otherwise",
        iterations: u64 [""] "minimizer iterations of this step",
        status: String [""] "minimizer status",
        cache_key: String [""] "cache key of the protocol task",
    }
}

crate::declare_table! {
    /// One row per radial bin of one packing's RDF.
    pub struct RdfRow => "rdf",
        "radial distribution function of centroids: one row per bin per packing",
        sorted by ["study", "shape", "s", "cell", "n", "seed", "p_ext", "r"] {
        ..realization,
        p_ext: f64 ["Y"] "external pressure of the packing",
        r: f64 ["V_p^(1/3)"] "bin centre r (centroid separation, minimum image in the triclinic cell)",
        r_over_rmin: f64 ["1"] "r / R_min, R_min = minimum centroid separation of two touching grains",
        g: f64 ["1"] "g(r) = n_k / (N rho dV_k): ordered pair count of the bin over N pairs per grain at the ideal-gas density rho = N / V (bins of width analysis.rdf_r_max / analysis.rdf_bins R_min; T uses its own bins, packings.t_bin_width)",
    }
}

crate::declare_table! {
    /// One row per angle of a face-face alignment PDF.
    pub struct ThetaFfRow => "theta_ff",
        "PDF of the face-face alignment angle theta_ff (bounded reflection KDE): one row per angle per packing",
        sorted by ["study", "shape", "s", "cell", "n", "seed", "theta_deg"] {
        ..realization,
        theta_deg: f64 ["deg"] "theta_ff = min over face pairs of the angle between n_f and -n_f'",
        pdf: f64 ["1/deg"] "probability density of theta_ff",
        bandwidth_deg: f64 ["deg"] "KDE bandwidth",
    }
}

crate::declare_table! {
    /// One row per face-face cluster.
    pub struct ClusterRow => "clusters",
        "face-face clusters (connected components of the face-face contact graph): one row per cluster",
        sorted by ["study", "shape", "s", "cell", "n", "seed", "cluster"] {
        ..realization,
        cluster: u64 [""] "cluster index, 0 = largest (ties by smallest grain index)",
        size: u64 [""] "number of grains in the cluster",
        face_contacts: u64 [""] "number of face-face contacts inside the cluster",
        winding_rank: u64 [""] "rank (0 to 3) of the lattice spanned by the cluster's windings",
        percolating: bool [""] "winding_rank > 0: the cluster wraps the periodic cell",
    }
}

crate::declare_table! {
    /// One row per minimizer iteration of a traced run (Fig. 1c).
    pub struct TraceRow => "trace",
        "minimization trace of a jam (Fig. 1c): one row per recorded iteration",
        sorted by ["study", "shape", "s", "cell", "n", "seed", "iteration"] {
        ..realization,
        p_ext: f64 ["Y"] "external pressure",
        iteration: u64 [""] "minimizer iteration",
        phi: f64 ["1"] "packing fraction",
        p_ratio: f64 ["1"] "p_int / p_ext",
        enthalpy: f64 ["Y V_p"] "generalized enthalpy H",
        grad_norm: f64 ["1"] "the convergence residual: the largest of the relative residuals of sim::Residuals (gradient, force, torque, pressure, stress: forces over p_ext V_p^(2/3), stresses over p_ext)",
    }
}

crate::declare_table! {
    /// One row per minimization run of a method comparison.
    pub struct MethodRow => "methods",
        "speed against accuracy: one row per run of a minimizer with given settings",
        sorted by ["study", "shape", "n", "seed", "minimizer", "settings", "p_ext"] {
        study: String [""] "study name",
        shape: String [""] "grain shape",
        n: u64 [""] "number of grains N",
        seed: u64 [""] "seed of the initial state",
        cell: String [""] "cell mode",
        minimizer: String [""] "lbfgs, fire or cg",
        lbfgs_memory: Option<u64> [""] "L-BFGS memory (stored pairs); null for FIRE and CG",
        settings: String [""] "canonical settings of the run (tolerance, ladder length, caps), key=value joined by ';'",
        tolerance: f64 ["1"] "convergence tolerance on the force residual (protocol.tolerances.gradient: max net grain force over p_ext V_p^(2/3))",
        ladder_len: u64 [""] "number of ladder pressures used for phi_J",
        p_ext: f64 ["Y"] "lowest external pressure reached",
        iterations: u64 [""] "total minimizer iterations",
        evaluations: u64 [""] "total energy-and-gradient evaluations of the jam and its ladder steps: the machine-independent cost (CPU seconds are in `timings`, by task_keys)",
        task_keys: String [""] "cache keys of the run's tasks (jam, then the ladder steps), joined by ';': the keys of its rows in `timings`",
        converged: bool [""] "every minimization of the run converged",
        status: String [""] "status of the last minimization",
        phi_j: Option<f64> ["1"] "phi_J obtained; null if the run failed",
        phi_j_error: Option<f64> ["1"] "|phi_J - phi_J,ref|, reference = the tightest-setting run of the same packing",
    }
}

crate::declare_table! {
    /// One row per task of the last run that completed the release: the machine times the
    /// cache recorded for the run that produced the task's entry.
    pub struct TimingRow => "timings",
        "machine times: one row per task of the run that wrote the release, as the cache recorded them for the run that produced each entry. Written by `jamflow run` beside the release, not by the tables task, and read by no figure: it is the one table whose bytes differ between machines and runs; join it to the other tables by cache_key",
        sorted by ["task"] {
        task: String [""] "task name (its slot in the plan, e.g. jam/tetrahedron/N400/seed1/variable)",
        kind: String [""] "task kind (jam, relax, phi_j, analyze, shear, analyze_shear, aggregate, figure, tables, report)",
        cache_key: String [""] "content-hash cache key of the task (packings.cache_key, ladder.cache_key, methods.task_keys)",
        wall_s: f64 ["s"] "wall time of the run that produced the entry",
        cpu_s: Option<f64> ["s"] "CPU time of the task's threads in that run; null for entries cached before the executor recorded CPU time",
    }
}

/// Every table of the data release, in the order of the data dictionary.
pub fn all_specs() -> [&'static TableSpec; 10] {
    static ALL: [TableSpec; 10] = [
        PackingRow::SPEC,
        LadderRow::SPEC,
        ShearRow::SPEC,
        RdfRow::SPEC,
        ThetaFfRow::SPEC,
        ClusterRow::SPEC,
        TraceRow::SPEC,
        MethodRow::SPEC,
        crate::summary::SummaryRow::SPEC,
        TimingRow::SPEC,
    ];
    std::array::from_fn(|i| &ALL[i])
}

/// The spec of the table named `name`, if it is one of [`all_specs`].
pub fn spec_by_name(name: &str) -> Option<&'static TableSpec> {
    all_specs().into_iter().find(|s| s.name == name)
}
