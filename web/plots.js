// What every plot on the page shares.

/// A plot's size from its box (a `small` one is shorter).
export function plotSize(el) {
  const w = el.clientWidth || 600;
  return { width: w, height: el.classList.contains("small") ? 170 : 260 };
}

/// Tick labels in seconds with as many decimals as the ticks' spacing needs
/// (0.5 s apart: "1.5 s", not two "2 s").
export function secondsAxis() {
  return (u, ticks, _axis, _space, incr) => {
    const d = incr >= 1 || !incr ? 0 : Math.min(3, Math.ceil(-Math.log10(incr)));
    return ticks.map((t) => `${t.toFixed(d)} s`);
  };
}
