//! The project's result tables (the data release) and the speed-versus-accuracy table, declared
//! once each: field name = column name, with its unit and meaning. The data dictionary
//! `reports/data/README.md` is generated from these declarations ([`crate::data_dictionary`]).
//!
//! Units: Y = 1 (stresses, and energies in Y V_p), V_p = 1, lengths in V_p^(1/3); stresses are
//! compression positive. Labels shared by every table: `study` (study name in `studies/`),
//! `shape` (`tetrahedron`, `cube`, `octahedral`, `sphere`), `s` (octahedral-family shape
//! parameter, null for other shapes), `cell` (`variable` or `fixed-shape`), `n` (grains),
//! `seed` (the ChaCha seed of the initial state); they are declared once, in
//! [`declare_table!`](crate::declare_table)'s `..realization` columns.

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
        phi_j_reliable: Option<bool> [""] "false when fewer than 3 converged rungs entered the phi_J fit (figures draw such phi_J as open markers); null when the fit does not say (files written before the flag) or there is no phi_J",
        phi_j_rungs_used: Option<u64> [""] "number of ladder rungs (packings of the ladder) that entered the phi_J fit; null without a phi_J fit",
        phi_j_pressures_used: Option<String> ["Y"] "external pressures of the rungs that entered the phi_J fit, in ladder order, joined by ';' (e.g. 1e-4;5e-5;2e-5)",
        t_order: Option<f64> ["1"] "translational order T = (1/(r_max - r_min)) int |g(r) - 1| dr over [R_min, 4 R_min], R_min = minimum centroid separation of two touching grains; null for packings not analysed (analysis.at)",
        t_order_literal: Option<f64> ["1"] "T with the paper's literal R_min (half the minimum centroid separation)",
        t_order_random: Option<f64> ["1"] "random baseline of t_order: T of an ideal gas (N uniformly random points) at the same N, density, bins and normalisation, from Poisson pair counts in closed form; the statistical floor of t_order, falling as 1/sqrt(N t_bin_width)",
        t_bin_width: Option<f64> ["1"] "bin width of the histogram t_order integrates, in units of R_min (default 0.1; g(r) is normalised by N rho dV_k, N pairs per grain, so an ideal gas of N points reads (N-1)/N)",
        z: f64 ["1"] "mean contact number Z = 2 N_contacts / N, rattlers included",
        z_no_rattlers: f64 ["1"] "mean contact number over non-rattlers (grains with at least 4 contacts, repeated until stable)",
        z_ff: f64 ["1"] "face-face contact number Z_ff = 2 N_ff / N (theta_ff below the face-face threshold)",
        s2_lambda_q: Option<f64> ["1"] "nematic order in the standard uniaxial convention, lambda_max(Q), Q = (1/N) sum (3/2 u u - I/2) over the grains' {100} axes sorted to three directors, largest director; null for shapes without cubic symmetry and for packings not analysed (analysis.at: jammed analyses only the packing at p_jam)",
        s2_prime: Option<f64> ["1"] "nematic order 2 lambda_max(Q') - 1 with Q' = (1/N) sum u u (the paper's formula applied to Q'); equals (4 s2_lambda_q - 1)/3",
        s2_literal: Option<f64> ["1"] "nematic order 2 lambda_max(Q) - 1 with Q as in s2_lambda_q: the paper's formula taken literally, the convention its S2 ~ 0.2 fits and the one Figs. 5a, 5b, 6 and 8c plot; equals 2 s2_lambda_q - 1",
        s2_lambda_q_random: Option<f64> ["1"] "mean of s2_lambda_q over uniformly random orientations of the same N (the director sorting makes random orientations score above 0: the baseline); null when the study skips the baseline",
        s2_lambda_q_random_sd: Option<f64> ["1"] "sample standard deviation of s2_lambda_q over the random draws",
        s2_prime_random: Option<f64> ["1"] "mean of s2_prime over uniformly random orientations of the same N",
        s2_prime_random_sd: Option<f64> ["1"] "sample standard deviation of s2_prime over the random draws",
        s2_literal_random: Option<f64> ["1"] "mean of s2_literal over uniformly random orientations of the same N (0.121 at N = 1600); the figures' baseline band is this mean +- 2 s2_literal_random_sd",
        s2_literal_random_sd: Option<f64> ["1"] "sample standard deviation of s2_literal over the random draws",
        tau_max: f64 ["Y"] "maximum shear stress: half the spread of the principal stresses of sym(sigma_int)",
        p_ratio: f64 ["1"] "p_int / p_ext, p_int = tr(sigma_int)/3",
        cell_freed_iteration: Option<u64> [""] "variable-cell jams: iteration (counted from the dilute start, as the trace's) at which the fixed-shape precompression ended and the six g_ij were freed; null for ladder steps, fixed-shape cells and jams recorded before this was kept",
        cell_freed_phi: Option<f64> ["1"] "packing fraction when the cell shape was freed",
        cell_freed_z: Option<f64> ["1"] "contact number Z when the cell shape was freed",
        cell_freed_p_ratio: Option<f64> ["1"] "p_int / p_ext when the cell shape was freed",
        cell_freed_reason: Option<String> [""] "which criterion ended the precompression, as the jam records it",
        enthalpy: f64 ["Y V_p"] "generalized enthalpy H = U + p_ext V + tr(Sigma g)/2 at the end",
        iterations: u64 [""] "minimizer iterations of the run that produced this packing",
        status: String [""] "minimizer status: converged (residuals met), settled (φ and ⟨δ⟩ stationary within the guard, sim::protocol::Settle), skipped (not run: its input had not reached an accepted state), iteration_cap, line_search_failure, non_finite or interrupted",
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
        in_fit: bool [""] "whether this step entered the phi_J fit (phi_j.json's rungs[].used: a rung whose minimization did not end in an accepted state is left out; files without rungs: pressures_used)",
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
        s2_lambda_q: Option<f64> ["1"] "nematic order lambda_max(Q) of this step (as packings.s2_lambda_q); null for grains without cubic symmetry",
        s2_prime: Option<f64> ["1"] "nematic order 2 lambda_max(Q') - 1 of this step (as packings.s2_prime)",
        s2_literal: Option<f64> ["1"] "nematic order 2 lambda_max(Q) - 1 of this step, the paper's convention (as packings.s2_literal; plotted in Fig. 6)",
        iterations: u64 [""] "minimizer iterations of this step",
        status: String [""] "minimizer status",
        stable: bool [""] "the shear task judged the step stable: the minimizer converged and the strain jump is at most 3 (src/tasks/shear.rs, YIELD_JUMP); the way up of a ramp ends at its first unstable step and unloads from there",
        strain_jump: Option<f64> ["1"] "shear strain of the step beyond the elastic response, |d(-eps_xy) - c_0 d(Delta tau_xy)| / (c_0 delta_tau), c_0 the compliance of the first loading step and delta_tau the schedule's first increment; null up to and including that step",
        cache_key: String [""] "cache key of the protocol task",
    }
}

crate::declare_table! {
    /// One row per shear history: its modulus and where it yielded.
    pub struct ShearSummaryRow => "shear_summary",
        "one row per shear history (protocol and schedule from a jammed state): the differential shear modulus and the yield bracket, the first loading step judged unstable (shear_history.stable) and the largest stress withstood before it",
        sorted by ["study", "shape", "s", "cell", "n", "seed", "protocol", "schedule"] {
        ..realization,
        protocol: String [""] "oscillatory or ramp",
        schedule: String [""] "schedule name in the study",
        p_ext: f64 ["Y"] "external pressure held during the protocol",
        steps: u64 [""] "steps run, t = 0 included (a ramp that yields unloads from its first unstable step, so it runs fewer than 2 steps + 1)",
        max_dtau_over_p: f64 ["1"] "largest |Delta tau_xy| / p_ext applied (for a ramp that yields: the stress it unloaded from)",
        modulus: Option<f64> ["Y"] "differential shear modulus G = d(Delta tau_xy)/d(-eps_xy) over the first quarter of the loading branch before yield; null with fewer than two stable samples",
        yielded: bool [""] "a loading step after t = 0 was judged unstable",
        yield_reason: Option<String> [""] "not_converged (the step's minimizer stopped otherwise than converged) or strain_jump (it converged after a strain jump above the threshold); null without yield",
        yield_step: Option<u64> [""] "step index (shear_history.step) of the first unstable step",
        yield_t: Option<f64> ["1"] "pseudo-time of the first unstable step",
        tau_y_last_stable_over_p: Option<f64> ["1"] "lower end of the yield bracket: the largest |Delta tau_xy| / p_ext withstood by the stable steps before the first unstable one",
        tau_y_first_unstable_over_p: Option<f64> ["1"] "upper end of the yield bracket: |Delta tau_xy| / p_ext of the first unstable step; the yield stress lies in (lower, upper] when tau_y_bracketed",
        tau_y_bracketed: Option<bool> [""] "the first unstable step was at a larger |Delta tau_xy| than every stable step before it (false: a plastic event at an amplitude withstood before, e.g. on a later cycle)",
        yield_strain_jump: Option<f64> ["1"] "strain jump of the first unstable step (shear_history.strain_jump)",
        cache_key: String [""] "cache key of the shear analysis task",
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
        iteration: u64 [""] "minimizer iteration, counted from the dilute start through both stages",
        stage: u64 [""] "0 = fixed-shape precompression (cell shape held cubic), 1 = the final minimization (variable cell: all six g_ij free); traces recorded before stages were kept are all 1",
        phi: f64 ["1"] "packing fraction",
        p_ratio: f64 ["1"] "p_int / p_ext",
        enthalpy: f64 ["Y V_p"] "generalized enthalpy H",
        mean_depth: Option<f64> ["V_p^(1/3)"] "mean contact depth <delta> (null when the trace does not record it)",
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
        stop: String [""] "stop rule of the ladder's rungs: residuals (tolerances met) or settled (also when phi and <delta> have settled; docs/protocol.md); jams stop on residuals",
        settings: String [""] "canonical settings of the run (tolerance, ladder length, caps), key=value joined by ';'",
        tolerance: f64 ["1"] "convergence tolerance on the force residual (protocol.tolerances.gradient: max net grain force over p_ext V_p^(2/3))",
        ladder_len: u64 [""] "number of ladder pressures used for phi_J",
        p_ext: f64 ["Y"] "lowest external pressure reached",
        iterations: u64 [""] "total minimizer iterations",
        evaluations: u64 [""] "total energy-and-gradient evaluations of the jam and its ladder steps: the machine-independent cost (CPU seconds are in `timings`, by task_keys)",
        task_keys: String [""] "cache keys of the run's tasks (jam, then the ladder steps), joined by ';': the keys of its rows in `timings`",
        converged: bool [""] "every minimization of the run ended converged or settled",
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

#[cfg(test)]
pub(crate) mod tests {
    use super::PackingRow;

    /// A packing row of plausible values, for tests to override field by field.
    pub(crate) fn packing_row() -> PackingRow {
        PackingRow {
            study: "st".into(),
            shape: "tetrahedron".into(),
            s: None,
            n: 100,
            seed: 1,
            cell: "variable".into(),
            p_ext: 1e-4,
            phi: 0.63,
            phi_j: None,
            phi_j_err: None,
            phi_j_reliable: None,
            phi_j_rungs_used: None,
            phi_j_pressures_used: None,
            t_order: Some(0.06),
            t_order_literal: None,
            t_order_random: None,
            t_bin_width: None,
            z: 6.0,
            z_no_rattlers: 6.2,
            z_ff: 1.0,
            s2_lambda_q: None,
            s2_prime: None,
            s2_literal: None,
            s2_lambda_q_random: None,
            s2_lambda_q_random_sd: None,
            s2_prime_random: None,
            s2_prime_random_sd: None,
            s2_literal_random: None,
            s2_literal_random_sd: None,
            tau_max: 1e-7,
            p_ratio: 1.0,
            cell_freed_iteration: None,
            cell_freed_phi: None,
            cell_freed_z: None,
            cell_freed_p_ratio: None,
            cell_freed_reason: None,
            enthalpy: 0.0,
            iterations: 10,
            status: "converged".into(),
            code_fingerprint: "f".into(),
            cache_key: "k".into(),
        }
    }
}
