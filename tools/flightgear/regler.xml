<?xml version="1.0"?>
<!--
  FlightGear generic protocol: one regler live vehicle datagram per frame, as
  regler cue reads it live (with the options input udp:PORT and clock 0.004; JSON, one line
  a datagram):
    {"t": SIM_TIME_S, "acc": [ax, ay, az], "omega": [wx, wy, wz]}
  acc: the specific force at the pilot less gravity's (0, 0, g), m/s², regler's vehicle frame
  (x forward, y left, z up); omega: the body rates, rad/s, the same frame. FlightGear's pilot
  accelerations are in ft/s² and its body axes x forward, y right, z down: the factors turn
  them (y and z change sign), the offset takes g out of z. There is no sequence number:
  regler derives it from the sim time (the millisecond), so a sample is judged stale or not
  by its time.

  Install: copy this file into FlightGear's Protocol folder ($FG_ROOT/Protocol/regler.xml),
  then start fgfs with the option generic=socket,out,50,127.0.0.1,59160,udp,regler (and
  fdm=jsb, aircraft=c172p, as docs/cueing.md shows; no double hyphen may stand in an XML
  comment, so the options are named without theirs here).
  (the chunk formats carry the JSON punctuation; FlightGear's generic protocol is described
  in its Docs/README.protocol: chunk, format, factor, offset, var_separator, line_separator).
  The factor multiplies, then the offset adds (as the README's Celsius-to-Fahrenheit example
  reads). Written from that description and run with FlightGear 2020.3.16 (Debian): its
  datagrams parse, level flight reads acc near (0, 0, 0); tools/flightgear/chain.py runs the
  whole chain with it (BENCHMARKS.md).
-->
<PropertyList>
  <generic>
    <output>
      <binary_mode>false</binary_mode>
      <var_separator>, </var_separator>
      <line_separator>newline</line_separator>

      <chunk>
        <name>sim time (s)</name>
        <type>float</type>
        <format>{"t": %.4f</format>
        <node>/sim/time/elapsed-sec</node>
      </chunk>
      <chunk>
        <name>specific force x, forward (ft/s² to m/s²)</name>
        <type>float</type>
        <format>"acc": [%.5f</format>
        <node>/accelerations/pilot/x-accel-fps_sec</node>
        <factor>0.3048</factor>
      </chunk>
      <chunk>
        <name>specific force y, right to left (ft/s² to m/s²)</name>
        <type>float</type>
        <format>%.5f</format>
        <node>/accelerations/pilot/y-accel-fps_sec</node>
        <factor>-0.3048</factor>
      </chunk>
      <chunk>
        <name>specific force z, down to up, gravity out (ft/s² to m/s²)</name>
        <type>float</type>
        <format>%.5f]</format>
        <node>/accelerations/pilot/z-accel-fps_sec</node>
        <factor>-0.3048</factor>
        <offset>-9.80665</offset>
      </chunk>
      <chunk>
        <name>roll rate p (rad/s)</name>
        <type>float</type>
        <format>"omega": [%.6f</format>
        <node>/orientation/p-body</node>
      </chunk>
      <chunk>
        <name>pitch rate q, to regler's y left (rad/s)</name>
        <type>float</type>
        <format>%.6f</format>
        <node>/orientation/q-body</node>
        <factor>-1</factor>
      </chunk>
      <chunk>
        <name>yaw rate r, to regler's z up (rad/s)</name>
        <type>float</type>
        <format>%.6f]}</format>
        <node>/orientation/r-body</node>
        <factor>-1</factor>
      </chunk>
    </output>
  </generic>
</PropertyList>
