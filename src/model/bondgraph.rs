//! Bond graph of docs/model.md §12 as Graphviz DOT: zones a–e as clusters, each storage element
//! labelled with its state.

use super::{Derived, Params};
use crate::error::Result;
use std::fmt::Write;

/// DOT text of the mechanism's bond graph.
pub fn dot(p: &Params) -> Result<String> {
    let d = Derived::new(p)?;
    let n = d.rollers;
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(w, "digraph prsm {{");
    let _ = writeln!(
        w,
        "  rankdir=LR; node [shape=plaintext, fontname=\"Helvetica\"];"
    );
    let _ = writeln!(
        w,
        "  label=\"PRSM bond graph: {} rollers x {} threads (docs/model.md §12)\";",
        n, d.threads
    );
    let _ = writeln!(w, "  subgraph cluster_a {{ label=\"zone a: screw\";");
    let _ = writeln!(
        w,
        "    Sf_in [label=\"Sf: omega_in(t)\"]; J1 [label=\"1 (omega_in - omega_S)\"];"
    );
    let _ = writeln!(
        w,
        "    C_K1 [label=\"C: K1 = {:.4e} N m/rad\\nstate phi\"]; R_c1 [label=\"R: c1 = {:.4e}\"];",
        d.k1, d.c1
    );
    let _ = writeln!(w, "    J_S [label=\"1 (omega_S)\"]; I_Jeq [label=\"I: J_eq = {:.4e} kg m2\\nstate omega_S\"];", d.j_eq);
    let _ = writeln!(
        w,
        "    TF_spin [label=\"TF: w_R/w_S = {:.4}\"]; TF_rev [label=\"TF: w_e/w_S = {:.4}\"];",
        d.spin_ratio, d.revolution_ratio
    );
    let _ = writeln!(w, "    TF_slide [label=\"TF: s d_S/2 = {:.4e} m\"]; R_roll [label=\"R: rolling (modulated by sum F_n)\"];", d.slide_lever);
    for i in 0..n {
        let _ = writeln!(w, "    R_LuGre_{i} [label=\"R: LuGre roller {i} (modulated by F_n,SR,{i})\\nstate beta_{i}\"];");
    }
    let _ = writeln!(w, "  }}");
    let _ = writeln!(
        w,
        "  subgraph cluster_b {{ label=\"zone b: screw-roller contacts\";"
    );
    let _ = writeln!(w, "    TF_a [label=\"TF: a = {:.4e} m/rad\"];", d.a);
    for i in 0..n {
        let _ = writeln!(w, "    C_SR_{i} [label=\"switched C_SR,{i} || R_SR,{i}\\n{} flank pairs\\nstate z_SR,{i}\"];", d.threads);
    }
    let _ = writeln!(w, "  }}");
    let _ = writeln!(w, "  subgraph cluster_c {{ label=\"zone c: rollers\";");
    for i in 0..n {
        let _ = writeln!(
            w,
            "    I_R_{i} [label=\"I: m_R = {:.4e} kg\\nstate v_R,{i}\"];",
            d.m_r
        );
    }
    let _ = writeln!(w, "  }}");
    let _ = writeln!(
        w,
        "  subgraph cluster_d {{ label=\"zone d: roller-nut contacts\";"
    );
    for i in 0..n {
        let _ = writeln!(w, "    C_RN_{i} [label=\"switched C_RN,{i} || R_RN,{i}\\n{} flank pairs\\nstate z_RN,{i}\"];", d.threads);
    }
    let _ = writeln!(w, "  }}");
    let _ = writeln!(
        w,
        "  subgraph cluster_e {{ label=\"zone e: nut and screw axial support\";"
    );
    let _ = writeln!(
        w,
        "    I_N [label=\"I: m_N = {:.4e} kg\\nstate v_N\"]; Se_F [label=\"Se: -F_a(t)\"];",
        d.m_n
    );
    let _ = writeln!(w, "    I_S [label=\"I: m_S = {:.4e} kg\\nstate v_S\"]; C_K2 [label=\"C: K2 = {:.4e} N/m\\nstate x_S\"]; R_c2 [label=\"R: c2 = {:.4e}\"];", d.m_s, d.k2, d.c2);
    let _ = writeln!(w, "  }}");
    let _ = writeln!(
        w,
        "  Sf_in -> J1; J1 -> C_K1; J1 -> R_c1; J1 -> J_S; J_S -> I_Jeq;"
    );
    let _ = writeln!(
        w,
        "  I_Jeq -> TF_spin; I_Jeq -> TF_rev; J_S -> TF_slide; J_S -> R_roll; J_S -> TF_a;"
    );
    for i in 0..n {
        let _ = writeln!(w, "  TF_slide -> R_LuGre_{i}; TF_a -> C_SR_{i}; I_S -> C_SR_{i}; C_SR_{i} -> I_R_{i}; I_R_{i} -> C_RN_{i}; C_RN_{i} -> I_N;");
    }
    let _ = writeln!(w, "  Se_F -> I_N; I_S -> C_K2; I_S -> R_c2;");
    let _ = writeln!(w, "}}");
    Ok(s)
}
