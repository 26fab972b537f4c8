#!/usr/bin/env bash
# Usage: benchmarks/identity/run.sh OUT -- flies the identity configurations with the lpvjax on PATH (the active
# venv; PYTHONPATH=CHECKOUT for another checkout) into OUT: two designs, six threshold files, 33 simulations
# covering every static branch of the loop. Compare two such folders with compare.py (QUICK=1: a subset).
set -u
OUT=$(realpath -m "$1"); SC=$(cd "$(dirname "$0")" && pwd)/scenarios
mkdir -p $OUT; cd $OUT
L() { echo "== $*" >> $OUT/log.txt; "$@" >> $OUT/log.txt 2>&1 || echo "FAILED rc=$? $*" >> $OUT/log.txt; }
[ -d dimu ] || L lpvjax design --out dimu -q
[ -d dpap ] || L lpvjax design --out dpap --residuals paper -q
S="--n 16 --seed 3 -q"
if [ "${QUICK:-0}" = 1 ]; then
  L lpvjax tune --design dimu --scenario $SC/fault-free.toml --n 200 --validate-n 100 --far 0.05 --out thr-imu.json -q
  L lpvjax tune --design dpap --scenario $SC/fault-free.toml --n 200 --validate-n 100 --far 0.05 --out thr-pap.json -q
  L lpvjax tune --design dimu --scenario $SC/fault-free.toml --n 200 --validate-n 100 --far 0.05 --detector cusum --calibration thr-imu.json --out thr-imu-cusum.json -q
  L lpvjax simulate --design dimu --scenario $SC/noise.toml $S --thresholds thr-imu.json --out s-imu-noise
  L lpvjax simulate --design dimu --scenario $SC/wind.toml $S --thresholds thr-imu.json --dtype float32 --out s-imu-f32
  L lpvjax simulate --design dpap --scenario $SC/sat.toml $S --thresholds thr-pap.json --out s-pap-sat
  L lpvjax simulate --design dimu --scenario $SC/plain.toml $S --thresholds thr-imu.json --reconfigure replace --out s-imu-rc-replace
  L lpvjax simulate --design dpap --scenario $SC/plain.toml $S --thresholds thr-pap.json --reconfigure accommodate --out s-pap-rc-accommodate
  L lpvjax simulate --design dimu --scenario $SC/plain.toml $S --thresholds thr-imu-cusum.json --out s-imu-det-cusum
  L lpvjax simulate --design dpap --scenario paper-faulty --n 8 --seed 1 -q --traces 2 --out s-pap-paperfaulty
  echo DONE >> $OUT/log.txt; exit 0
fi
for d in imu pap; do
  L lpvjax tune --design d$d --scenario $SC/fault-free.toml --n 200 --validate-n 100 --far 0.05 --out thr-$d.json -q
  for det in innovation cusum; do
    L lpvjax tune --design d$d --scenario $SC/fault-free.toml --n 200 --validate-n 100 --far 0.05 --detector $det --calibration thr-$d.json --out thr-$d-$det.json -q
  done
done
for sc in plain plant noise wind events imu sat yawobs truerot dsens ddyn; do
  L lpvjax simulate --design dimu --scenario $SC/$sc.toml $S --thresholds thr-imu.json --out s-imu-$sc
done
for sc in plain plant noise sat yawobs; do
  L lpvjax simulate --design dpap --scenario $SC/$sc.toml $S --thresholds thr-pap.json --out s-pap-$sc
done
L lpvjax simulate --design dimu --scenario paper-faulty --n 8 --seed 1 -q --out s-imu-paperfaulty
L lpvjax simulate --design dpap --scenario paper-faulty --n 8 --seed 1 -q --traces 2 --out s-pap-paperfaulty
L lpvjax simulate --design dimu --scenario $SC/plain.toml $S --out s-imu-nothr --traces 2
L lpvjax simulate --design dimu --scenario $SC/fault-free-rob.toml $S --thresholds thr-imu.json --out s-imu-ffrob
for rc in bank accommodate replace; do
  L lpvjax simulate --design dimu --scenario $SC/plain.toml $S --thresholds thr-imu.json --reconfigure $rc --out s-imu-rc-$rc
done
for rc in bank accommodate; do
  L lpvjax simulate --design dpap --scenario $SC/plain.toml $S --thresholds thr-pap.json --reconfigure $rc --out s-pap-rc-$rc
done
for rule in earliest window; do
  L lpvjax simulate --design dimu --scenario $SC/plain.toml $S --thresholds thr-imu.json --rule $rule --out s-imu-rule-$rule
done
for det in innovation cusum; do
  L lpvjax simulate --design dimu --scenario $SC/plain.toml $S --thresholds thr-imu-$det.json --out s-imu-det-$det
  L lpvjax simulate --design dpap --scenario $SC/plain.toml $S --thresholds thr-pap-$det.json --out s-pap-det-$det
done
L lpvjax simulate --design dimu --scenario $SC/wind.toml $S --thresholds thr-imu.json --dtype float32 --out s-imu-f32
L lpvjax simulate --design dimu --scenario $SC/plain.toml --n 40 --chunk 16 --seed 5 -q --thresholds thr-imu.json --reconfigure replace --out s-imu-chunk
echo DONE >> $OUT/log.txt
