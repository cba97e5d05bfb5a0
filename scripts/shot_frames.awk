# Makefile.shots' frame plan, one token per frame: FRAME:KEY+KEY+... (4-digit numbers), the
# keys the frame's edit is made from. A key frame uses its own key; a frame between two keys
# the bracketing pair (interp=smooth: the four keys around them, Catmull-Rom); a frame before
# the first key or after the last the nearest key (interp-keys clamps). So a key's spec
# reaches only the frames between its neighbouring keys.
# Variables: frames ("0-47", "0 5 9", "0-3 10"), keys ("0 24 47"), interp (linear|smooth).
function pad(x) { return sprintf("%04d", x) }
BEGIN {
  nk = split(keys, kraw, " ")
  for (i = 1; i <= nk; i++) k[i] = kraw[i] + 0
  for (i = 1; i <= nk; i++) for (j = i + 1; j <= nk; j++) if (k[j] < k[i]) { t = k[i]; k[i] = k[j]; k[j] = t }
  nf = split(frames, fraw, " ")
  out = ""
  for (i = 1; i <= nf; i++) {
    if (split(fraw[i], r, "-") == 2) { lo = r[1] + 0; hi = r[2] + 0 } else { lo = fraw[i] + 0; hi = lo }
    for (f = lo; f <= hi; f++) {
      if (nk == 0) { out = out " " pad(f) ":"; continue }
      if (f <= k[1]) { list = pad(k[1]) }
      else if (f >= k[nk]) { list = pad(k[nk]) }
      else {
        b = 1; while (k[b] <= f) b++
        a = b - 1
        if (k[a] == f) list = pad(f)
        else if (interp == "smooth") {
          list = ""
          lo4 = a > 1 ? a - 1 : a; hi4 = b < nk ? b + 1 : b
          for (q = lo4; q <= hi4; q++) list = list (q > lo4 ? "+" : "") pad(k[q])
        } else list = pad(k[a]) "+" pad(k[b])
      }
      out = out " " pad(f) ":" list
    }
  }
  print substr(out, 2)
}
