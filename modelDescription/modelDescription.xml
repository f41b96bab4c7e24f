<?xml version="1.0" encoding="UTF-8"?>
<!--
  The single source of truth of the FMU's interface.
  build.rs reads this file, checks it (value references, ModelStructure), replaces the
  guid placeholder with a name-based UUID of this text, and generates the Rust variable
  table, value references, typed parameter/output structs and accessors from it.
  Add a variable here and the Rust code that does not handle it stops compiling.
-->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="QuarterCarAirSuspension"
  guid="@GUID@"
  description="Quarter-car vehicle with a nonlinear air spring, hydraulic damper and point-contact tyre on an ISO 8608 random road; ride comfort by ISO 2631-1 (Wk-weighted r.m.s., VDV, MTVV) and road friendliness by the dynamic load coefficient. After Le Van Quynh and Vi Thi Phuong Thao, eqs. 1-12."
  author="QuarterCarAirSuspension developers"
  version="0.1.0"
  license="MIT OR Apache-2.0"
  generationTool="quarter_car_air_suspension build.rs"
  variableNamingConvention="flat"
  numberOfEventIndicators="2">

  <ModelExchange
    modelIdentifier="QuarterCarAirSuspension"
    needsExecutionTool="false"
    completedIntegratorStepNotNeeded="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="true"/>

  <CoSimulation
    modelIdentifier="QuarterCarAirSuspension"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="true"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="true"/>

  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="m/s1.75"/>
    <Unit name="m2"><BaseUnit m="2"/></Unit>
    <Unit name="m3"><BaseUnit m="3"/></Unit>
    <Unit name="1/m"><BaseUnit m="-1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="Hz"><BaseUnit s="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="Pa"><BaseUnit kg="1" m="-1" s="-2"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusWarning" description="Messages logged with status fmi2Warning"/>
    <Category name="logStatusDiscard" description="Messages logged with status fmi2Discard"/>
    <Category name="logStatusError" description="Messages logged with status fmi2Error"/>
    <Category name="logStatusFatal" description="Messages logged with status fmi2Fatal"/>
    <Category name="logCalls" description="Every FMI function call with its arguments"/>
    <Category name="logSolver" description="Internal solver: substeps, road generation, evaluation window"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="200" stepSize="0.005"/>

  <VendorAnnotations>
    <!-- The switches are Integer variables (libcosim and Ecos ignore FMI 2.0 enumeration
         variables); their item names stay machine-readable here. -->
    <Tool name="qcar">
      <Switches>
        <Switch variable="airSpring" type="AirSpringModel" description="Air-spring force law">
          <Item name="Nonlinear" value="1" description="Polytropic gas p_e V_e^n = const with stroke-dependent volume and area (eqs. 4, 9)"/>
          <Item name="Linear" value="2" description="Constant stiffness k_air0 of eq. 8 at design height"/>
        </Switch>
        <Switch variable="roadSource" type="RoadSource" description="Where the road elevation under the tyre comes from">
          <Item name="Internal" value="1" description="ISO 8608 random road generated inside the FMU (roadClass, roadSeed, n_min, n_max)"/>
          <Item name="External" value="2" description="Road elevation and its rate from the inputs q_in and dq_in"/>
        </Switch>
        <Switch variable="roadClass" type="RoadClass" description="ISO 8608 road class; Gd(n0) is the geometric mean of the class">
          <Item name="A" value="1" description="Gd(n0) = 16e-6 m3 (very good)"/>
          <Item name="B" value="2" description="Gd(n0) = 64e-6 m3 (good)"/>
          <Item name="C" value="3" description="Gd(n0) = 256e-6 m3 (average)"/>
          <Item name="D" value="4" description="Gd(n0) = 1024e-6 m3 (poor)"/>
          <Item name="E" value="5" description="Gd(n0) = 4096e-6 m3 (very poor)"/>
          <Item name="F" value="6" description="Gd(n0) = 16384e-6 m3"/>
          <Item name="G" value="7" description="Gd(n0) = 65536e-6 m3"/>
          <Item name="H" value="8" description="Gd(n0) = 262144e-6 m3"/>
        </Switch>
        <Switch variable="comfortLevel" type="ComfortLevel" description="ISO 2631-1 Annex C comfort reaction, non-overlapping bands at 0.315, 0.63, 1.0, 1.6, 2.5 m/s2">
          <Item name="NotUncomfortable" value="1" description="a_wb &lt; 0.315 m/s2"/>
          <Item name="ALittleUncomfortable" value="2" description="0.315 &lt;= a_wb &lt; 0.63 m/s2"/>
          <Item name="FairlyUncomfortable" value="3" description="0.63 &lt;= a_wb &lt; 1.0 m/s2"/>
          <Item name="Uncomfortable" value="4" description="1.0 &lt;= a_wb &lt; 1.6 m/s2"/>
          <Item name="VeryUncomfortable" value="5" description="1.6 &lt;= a_wb &lt; 2.5 m/s2"/>
          <Item name="ExtremelyUncomfortable" value="6" description="a_wb &gt;= 2.5 m/s2"/>
        </Switch>
      </Switches>
    </Tool>
  </VendorAnnotations>

  <ModelVariables>
    <!-- 1 --><ScalarVariable name="m_s" valueReference="0" causality="parameter" variability="fixed" description="Sprung mass (vehicle body), paper m_b"><Real unit="kg" start="4871" min="0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="m_u" valueReference="1" causality="parameter" variability="fixed" description="Unsprung mass (axle and wheel), paper m_a"><Real unit="kg" start="1554" min="0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="c" valueReference="2" causality="parameter" variability="fixed" description="Damping coefficient of the hydraulic damper"><Real unit="N.s/m" start="25539" min="0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="k_t" valueReference="3" causality="parameter" variability="fixed" description="Tyre vertical stiffness"><Real unit="N/m" start="1.7933e6" min="0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="c_t" valueReference="4" causality="parameter" variability="fixed" description="Tyre vertical damping"><Real unit="N.s/m" start="2414" min="0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="p_a" valueReference="5" causality="parameter" variability="fixed" description="Atmospheric pressure"><Real unit="Pa" start="1e5" min="0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="p_0" valueReference="6" causality="parameter" variability="fixed" description="Gauge pressure in the air bag at design height (used unless levelling); must exceed -p_a"><Real unit="Pa" start="2.865e6"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="V_0" valueReference="7" causality="parameter" variability="fixed" description="Effective volume of the air bag at design height"><Real unit="m3" start="0.0333" min="0"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="A_0" valueReference="8" causality="parameter" variability="fixed" description="Effective area of the air bag at design height"><Real unit="m2" start="0.0906" min="0"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="n" valueReference="9" causality="parameter" variability="fixed" description="Polytropic exponent: 1 isothermal, 1.4 adiabatic"><Real unit="1" start="1.4" min="1" max="1.4"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="alpha" valueReference="10" causality="parameter" variability="fixed" description="Volume change per unit suspension extension, dV_e/dz (eq. 9 with the physical sign); the default equals A_0"><Real unit="m2" start="0.0906" min="0"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="beta" valueReference="11" causality="parameter" variability="fixed" description="Effective-area change per unit suspension compression, dA_e/d(compression) (eq. 8 term p_g dA_e/dz)"><Real unit="m" start="0"/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="g" valueReference="12" causality="parameter" variability="fixed" description="Gravitational acceleration"><Real unit="m/s2" start="9.81" min="0"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="airSpring" valueReference="13" causality="parameter" variability="fixed" description="Air-spring force law: 1 = Nonlinear (eqs. 4, 9), 2 = Linear (eq. 8 stiffness)"><Integer start="1" min="1" max="2"/></ScalarVariable>
    <!-- 15 --><ScalarVariable name="levelling" valueReference="14" causality="parameter" variability="fixed" description="If true, the bag pressure is set so that the static air-spring force carries the sprung weight: p_static = m_s g / A_0"><Boolean start="false"/></ScalarVariable>
    <!-- 16 --><ScalarVariable name="tyreLiftOff" valueReference="15" causality="parameter" variability="fixed" description="If true, the total tyre force never becomes tensile and the wheel may leave the road"><Boolean start="true"/></ScalarVariable>
    <!-- 17 --><ScalarVariable name="roadSource" valueReference="16" causality="parameter" variability="fixed" description="Road elevation under the tyre: 1 = Internal (the ISO 8608 generator), 2 = External (the inputs q_in, dq_in)"><Integer start="1" min="1" max="2"/></ScalarVariable>
    <!-- 18 --><ScalarVariable name="v" valueReference="17" causality="parameter" variability="fixed" description="Vehicle forward speed (internal road: x = v t)"><Real unit="m/s" start="20" min="0"/></ScalarVariable>
    <!-- 19 --><ScalarVariable name="maxSolverStep" valueReference="18" causality="parameter" variability="fixed" description="Largest internal RK4 substep inside fmi2DoStep, 0.1 us to 1 ms (see the sample-rate limit in the README)"><Real unit="s" start="0.001" min="1e-7" max="0.001"/></ScalarVariable>
    <!-- 20 --><ScalarVariable name="roadClass" valueReference="19" causality="parameter" variability="fixed" description="ISO 8608 road class of the internal road: 1 = A, 2 = B, 3 = C, 4 = D, 5 = E, 6 = F, 7 = G, 8 = H"><Integer start="2" min="1" max="8"/></ScalarVariable>
    <!-- 21 --><ScalarVariable name="roadSeed" valueReference="20" causality="parameter" variability="fixed" description="Seed of the random phases and frequency jitter of the internal road"><Integer start="1"/></ScalarVariable>
    <!-- 22 --><ScalarVariable name="n_min" valueReference="21" causality="parameter" variability="fixed" description="Lowest spatial frequency of the internal road"><Real unit="1/m" start="0.011" min="0"/></ScalarVariable>
    <!-- 23 --><ScalarVariable name="n_max" valueReference="22" causality="parameter" variability="fixed" description="Highest spatial frequency of the internal road"><Real unit="1/m" start="2.83" min="0" max="100"/></ScalarVariable>
    <!-- 24 --><ScalarVariable name="roadHarmonics" valueReference="23" causality="parameter" variability="fixed" description="Number of harmonics N of the superposition (eq. 10), one per equal band of n_min..n_max with jittered frequency; if N exceeds the frequency bins the road length resolves (1/roadPeriod apart), one harmonic per bin; the cost per step does not depend on N"><Integer start="1000000" min="1" max="1000000"/></ScalarVariable>
    <!-- 25 --><ScalarVariable name="roadLength" valueReference="24" causality="parameter" variability="fixed" description="Length of road that must not repeat; 0 = v times the experiment duration (10 km if no stop time is given); the grid is at least 2 roadHarmonics / (n_max - n_min) long"><Real unit="m" start="0" min="0" max="1e6"/></ScalarVariable>
    <!-- 26 --><ScalarVariable name="evaluationStart" valueReference="25" causality="parameter" variability="fixed" description="Start of the evaluation window of a_wb, DLC and the other statistics, counted from the start time (the default excludes the start-up transient of the 0.4 Hz high-pass)"><Real unit="s" start="10" min="0"/></ScalarVariable>
    <!-- 27 --><ScalarVariable name="p_static" valueReference="26" causality="calculatedParameter" variability="fixed" initial="calculated" description="Gauge bag pressure at design height in use (p_0, or m_s g / A_0 with levelling)"><Real unit="Pa"/></ScalarVariable>
    <!-- 28 --><ScalarVariable name="k_air0" valueReference="27" causality="calculatedParameter" variability="fixed" initial="calculated" description="Air-spring stiffness at design height, eq. 8"><Real unit="N/m"/></ScalarVariable>
    <!-- 29 --><ScalarVariable name="f_body" valueReference="28" causality="calculatedParameter" variability="fixed" initial="calculated" description="Undamped natural frequency of the body mode (k_air0, k_t)"><Real unit="Hz"/></ScalarVariable>
    <!-- 30 --><ScalarVariable name="f_wheel" valueReference="29" causality="calculatedParameter" variability="fixed" initial="calculated" description="Undamped natural frequency of the wheel-hop mode (k_air0, k_t)"><Real unit="Hz"/></ScalarVariable>
    <!-- 31 --><ScalarVariable name="F_s" valueReference="30" causality="calculatedParameter" variability="fixed" initial="calculated" description="Static tyre load (m_s + m_u) g, the denominator of DLC (eq. 12)"><Real unit="N"/></ScalarVariable>
    <!-- 32 --><ScalarVariable name="roadRmsTheory" valueReference="31" causality="calculatedParameter" variability="fixed" initial="calculated" description="r.m.s. road elevation of the ISO 8608 class over n_min..n_max: sqrt(Gd(n0) n0^2 (1/n_min - 1/n_max))"><Real unit="m"/></ScalarVariable>
    <!-- 33 --><ScalarVariable name="roadMemoryBytes" valueReference="32" causality="calculatedParameter" variability="fixed" initial="calculated" description="Memory held by the internal road grid of this instance"><Integer/></ScalarVariable>
    <!-- 34 --><ScalarVariable name="roadPeriod" valueReference="62" causality="calculatedParameter" variability="fixed" initial="calculated" description="Distance after which the internal road repeats: the length of its grid, at least the requested road length"><Real unit="m"/></ScalarVariable>
    <!-- 35 --><ScalarVariable name="q_in" valueReference="33" causality="input" variability="continuous" description="Road elevation under the tyre (roadSource = External); held over a communication step, or extrapolated with the derivatives set by fmi2SetRealInputDerivatives (orders 1, 2)"><Real unit="m" start="0"/></ScalarVariable>
    <!-- 36 --><ScalarVariable name="dq_in" valueReference="34" causality="input" variability="continuous" description="Rate of the road elevation under the tyre (roadSource = External); held over a communication step, or extrapolated with its derivatives"><Real unit="m/s" start="0"/></ScalarVariable>
    <!-- 37 --><ScalarVariable name="z_s" valueReference="35" causality="output" variability="continuous" description="Body (sprung mass) displacement from static equilibrium, up positive"><Real unit="m"/></ScalarVariable>
    <!-- 38 --><ScalarVariable name="z_u" valueReference="36" causality="output" variability="continuous" description="Axle (unsprung mass) displacement from static equilibrium, up positive"><Real unit="m"/></ScalarVariable>
    <!-- 39 --><ScalarVariable name="vz_s" valueReference="37" causality="output" variability="continuous" description="Body vertical velocity (the derivative of z_s)"><Real unit="m/s" derivative="37"/></ScalarVariable>
    <!-- 40 --><ScalarVariable name="vz_u" valueReference="38" causality="output" variability="continuous" description="Axle vertical velocity (the derivative of z_u)"><Real unit="m/s" derivative="38"/></ScalarVariable>
    <!-- 41 --><ScalarVariable name="a_s" valueReference="39" causality="output" variability="continuous" description="Body vertical acceleration (eq. 2; the derivative of vz_s)"><Real unit="m/s2" derivative="39"/></ScalarVariable>
    <!-- 42 --><ScalarVariable name="a_u" valueReference="40" causality="output" variability="continuous" description="Axle vertical acceleration (eq. 1; the derivative of vz_u)"><Real unit="m/s2" derivative="40"/></ScalarVariable>
    <!-- 43 --><ScalarVariable name="z_susp" valueReference="41" causality="output" variability="continuous" description="Suspension stroke z_s - z_u, extension positive"><Real unit="m"/></ScalarVariable>
    <!-- 44 --><ScalarVariable name="V_e" valueReference="42" causality="output" variability="continuous" description="Effective air-bag volume V_0 + alpha z_susp"><Real unit="m3"/></ScalarVariable>
    <!-- 45 --><ScalarVariable name="p_e" valueReference="43" causality="output" variability="continuous" description="Absolute air-bag pressure"><Real unit="Pa"/></ScalarVariable>
    <!-- 46 --><ScalarVariable name="k_air" valueReference="44" causality="output" variability="continuous" description="Current air-spring stiffness, eq. 7"><Real unit="N/m"/></ScalarVariable>
    <!-- 47 --><ScalarVariable name="F_air" valueReference="45" causality="output" variability="continuous" description="Total air-spring force (p_e - p_a) A_e pushing body and axle apart"><Real unit="N"/></ScalarVariable>
    <!-- 48 --><ScalarVariable name="F_t" valueReference="46" causality="output" variability="continuous" description="Dynamic tyre force: total tyre force minus the static load F_s (compression positive)"><Real unit="N"/></ScalarVariable>
    <!-- 49 --><ScalarVariable name="contact" valueReference="47" causality="output" variability="discrete" description="True while the tyre touches the road"><Boolean/></ScalarVariable>
    <!-- 50 --><ScalarVariable name="q" valueReference="48" causality="output" variability="continuous" description="Road elevation under the tyre"><Real unit="m"/></ScalarVariable>
    <!-- 51 --><ScalarVariable name="dq" valueReference="49" causality="output" variability="continuous" description="Rate of the road elevation under the tyre, v dq/dx"><Real unit="m/s"/></ScalarVariable>
    <!-- 52 --><ScalarVariable name="x" valueReference="50" causality="output" variability="continuous" description="Distance travelled, v (t - startTime)"><Real unit="m"/></ScalarVariable>
    <!-- 53 --><ScalarVariable name="a_w" valueReference="51" causality="output" variability="continuous" description="Body acceleration weighted by ISO 2631-1 Wk (Annex A filter)"><Real unit="m/s2"/></ScalarVariable>
    <!-- 54 --><ScalarVariable name="a_wb" valueReference="52" causality="output" variability="continuous" description="r.m.s. of a_w over the evaluation window, eq. 11"><Real unit="m/s2"/></ScalarVariable>
    <!-- 55 --><ScalarVariable name="DLC" valueReference="53" causality="output" variability="continuous" description="Dynamic load coefficient F_t_rms / F_s, eq. 12"><Real unit="1"/></ScalarVariable>
    <!-- 56 --><ScalarVariable name="F_t_rms" valueReference="54" causality="output" variability="continuous" description="r.m.s. of the dynamic tyre force over the evaluation window"><Real unit="N"/></ScalarVariable>
    <!-- 57 --><ScalarVariable name="comfortLevel" valueReference="55" causality="output" variability="discrete" description="ISO 2631-1 Annex C comfort reaction for the current a_wb: 1 = NotUncomfortable, 2 = ALittleUncomfortable, 3 = FairlyUncomfortable, 4 = Uncomfortable, 5 = VeryUncomfortable, 6 = ExtremelyUncomfortable"><Integer min="1" max="6"/></ScalarVariable>
    <!-- 58 --><ScalarVariable name="VDV" valueReference="56" causality="output" variability="continuous" description="Vibration dose value (integral of a_w^4 dt)^(1/4) over the window, ISO 2631-1 6.3.2"><Real unit="m/s1.75"/></ScalarVariable>
    <!-- 59 --><ScalarVariable name="MTVV" valueReference="57" causality="output" variability="continuous" description="Maximum transient vibration value: largest 1 s running r.m.s. of a_w in the window, ISO 2631-1 6.3.1 (Co-Simulation only; 0 in Model Exchange)"><Real unit="m/s2"/></ScalarVariable>
    <!-- 60 --><ScalarVariable name="crestFactor" valueReference="58" causality="output" variability="continuous" description="Peak |a_w| over a_wb in the window, ISO 2631-1 6.2.1 (in Model Exchange the peak is sampled at completed integrator steps and events)"><Real unit="1"/></ScalarVariable>
    <!-- 61 --><ScalarVariable name="z_susp_rms" valueReference="59" causality="output" variability="continuous" description="r.m.s. suspension stroke (working space) over the window"><Real unit="m"/></ScalarVariable>
    <!-- 62 --><ScalarVariable name="liftOffFraction" valueReference="60" causality="output" variability="continuous" description="Share of the window during which the tyre was off the road"><Real unit="1"/></ScalarVariable>
    <!-- 63 --><ScalarVariable name="evaluationTime" valueReference="61" causality="output" variability="continuous" description="Length of the evaluation window so far"><Real unit="s"/></ScalarVariable>
    <!-- 64 --><ScalarVariable name="evaluation" valueReference="63" causality="parameter" variability="fixed" description="If false, the Wk filter and the running statistics are not computed (a_w, a_wb, DLC and the other statistics stay 0): for co-simulations that need only the motion and forces"><Boolean start="true"/></ScalarVariable>
    <!-- 65 --><ScalarVariable name="wk_x1" valueReference="64" causality="local" variability="continuous" initial="exact" description="Wk filter state 1 of section 1 (band-limiting high-pass 0.4 Hz), controllable canonical form (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 66 --><ScalarVariable name="wk_x2" valueReference="65" causality="local" variability="continuous" initial="exact" description="Wk filter state 2 of section 1 (band-limiting high-pass 0.4 Hz), controllable canonical form (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 67 --><ScalarVariable name="wk_x3" valueReference="66" causality="local" variability="continuous" initial="exact" description="Wk filter state 1 of section 2 (band-limiting low-pass 100 Hz), controllable canonical form (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 68 --><ScalarVariable name="wk_x4" valueReference="67" causality="local" variability="continuous" initial="exact" description="Wk filter state 2 of section 2 (band-limiting low-pass 100 Hz), controllable canonical form (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 69 --><ScalarVariable name="wk_x5" valueReference="68" causality="local" variability="continuous" initial="exact" description="Wk filter state 1 of section 3 (acceleration-velocity transition 12.5 Hz), controllable canonical form (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 70 --><ScalarVariable name="wk_x6" valueReference="69" causality="local" variability="continuous" initial="exact" description="Wk filter state 2 of section 3 (acceleration-velocity transition 12.5 Hz), controllable canonical form (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 71 --><ScalarVariable name="wk_x7" valueReference="70" causality="local" variability="continuous" initial="exact" description="Wk filter state 1 of section 4 (upward step 2.37/3.35 Hz), controllable canonical form (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 72 --><ScalarVariable name="wk_x8" valueReference="71" causality="local" variability="continuous" initial="exact" description="Wk filter state 2 of section 4 (upward step 2.37/3.35 Hz), controllable canonical form (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 73 --><ScalarVariable name="int_aw2" valueReference="72" causality="local" variability="continuous" initial="exact" description="Integral of a_w^2 over the evaluation window (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 74 --><ScalarVariable name="int_Ft2" valueReference="73" causality="local" variability="continuous" initial="exact" description="Integral of F_t^2 over the evaluation window (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 75 --><ScalarVariable name="int_z2" valueReference="74" causality="local" variability="continuous" initial="exact" description="Integral of z_susp^2 over the evaluation window (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 76 --><ScalarVariable name="int_aw4" valueReference="75" causality="local" variability="continuous" initial="exact" description="Integral of a_w^4 over the evaluation window (a continuous state in Model Exchange)"><Real start="0"/></ScalarVariable>
    <!-- 77 --><ScalarVariable name="int_off" valueReference="76" causality="local" variability="continuous" initial="exact" description="Time without tyre contact in the evaluation window (a continuous state in Model Exchange)"><Real start="0" unit="s"/></ScalarVariable>
    <!-- 78 --><ScalarVariable name="der(wk_x1)" valueReference="77" causality="local" variability="continuous" initial="calculated" description="Time derivative of wk_x1"><Real derivative="65"/></ScalarVariable>
    <!-- 79 --><ScalarVariable name="der(wk_x2)" valueReference="78" causality="local" variability="continuous" initial="calculated" description="Time derivative of wk_x2"><Real derivative="66"/></ScalarVariable>
    <!-- 80 --><ScalarVariable name="der(wk_x3)" valueReference="79" causality="local" variability="continuous" initial="calculated" description="Time derivative of wk_x3"><Real derivative="67"/></ScalarVariable>
    <!-- 81 --><ScalarVariable name="der(wk_x4)" valueReference="80" causality="local" variability="continuous" initial="calculated" description="Time derivative of wk_x4"><Real derivative="68"/></ScalarVariable>
    <!-- 82 --><ScalarVariable name="der(wk_x5)" valueReference="81" causality="local" variability="continuous" initial="calculated" description="Time derivative of wk_x5"><Real derivative="69"/></ScalarVariable>
    <!-- 83 --><ScalarVariable name="der(wk_x6)" valueReference="82" causality="local" variability="continuous" initial="calculated" description="Time derivative of wk_x6"><Real derivative="70"/></ScalarVariable>
    <!-- 84 --><ScalarVariable name="der(wk_x7)" valueReference="83" causality="local" variability="continuous" initial="calculated" description="Time derivative of wk_x7"><Real derivative="71"/></ScalarVariable>
    <!-- 85 --><ScalarVariable name="der(wk_x8)" valueReference="84" causality="local" variability="continuous" initial="calculated" description="Time derivative of wk_x8"><Real derivative="72"/></ScalarVariable>
    <!-- 86 --><ScalarVariable name="der(int_aw2)" valueReference="85" causality="local" variability="continuous" initial="calculated" description="Time derivative of int_aw2"><Real derivative="73"/></ScalarVariable>
    <!-- 87 --><ScalarVariable name="der(int_Ft2)" valueReference="86" causality="local" variability="continuous" initial="calculated" description="Time derivative of int_Ft2"><Real derivative="74"/></ScalarVariable>
    <!-- 88 --><ScalarVariable name="der(int_z2)" valueReference="87" causality="local" variability="continuous" initial="calculated" description="Time derivative of int_z2"><Real derivative="75"/></ScalarVariable>
    <!-- 89 --><ScalarVariable name="der(int_aw4)" valueReference="88" causality="local" variability="continuous" initial="calculated" description="Time derivative of int_aw4"><Real derivative="76"/></ScalarVariable>
    <!-- 90 --><ScalarVariable name="der(int_off)" valueReference="89" causality="local" variability="continuous" initial="calculated" description="Time derivative of int_off"><Real derivative="77"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <!-- Outputs that are continuous states depend on themselves; the others are listed without
         dependencies (they may depend on every state and input). -->
    <Outputs>
      <Unknown index="37" dependencies="37"/>
      <Unknown index="38" dependencies="38"/>
      <Unknown index="39" dependencies="39"/>
      <Unknown index="40" dependencies="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="43"/>
      <Unknown index="44"/>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
      <Unknown index="56"/>
      <Unknown index="57"/>
      <Unknown index="58"/>
      <Unknown index="59"/>
      <Unknown index="60"/>
      <Unknown index="61"/>
      <Unknown index="62"/>
      <Unknown index="63"/>
    </Outputs>
    <Derivatives>
      <Unknown index="39" dependencies="39"/>
      <Unknown index="41" dependencies="37 38 39 40"/>
      <Unknown index="40" dependencies="40"/>
      <Unknown index="42" dependencies="37 38 39 40 35 36"/>
      <Unknown index="78" dependencies="66"/>
      <Unknown index="79" dependencies="37 38 39 40 65 66"/>
      <Unknown index="80" dependencies="68"/>
      <Unknown index="81" dependencies="37 38 39 40 65 66 67 68"/>
      <Unknown index="82" dependencies="70"/>
      <Unknown index="83" dependencies="67 68 69 70"/>
      <Unknown index="84" dependencies="72"/>
      <Unknown index="85" dependencies="69 70 71 72"/>
      <Unknown index="86" dependencies="69 70 71 72"/>
      <Unknown index="87" dependencies="35 36 38 40"/>
      <Unknown index="88" dependencies="37 38"/>
      <Unknown index="89" dependencies="69 70 71 72"/>
      <Unknown index="90" dependencies="35 36 38 40"/>
    </Derivatives>
    <!-- Every output, calculated parameter and state derivative is computed at initialization;
         with no dependencies attribute each depends on all knowns. -->
    <InitialUnknowns>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="43"/>
      <Unknown index="44"/>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
      <Unknown index="56"/>
      <Unknown index="57"/>
      <Unknown index="58"/>
      <Unknown index="59"/>
      <Unknown index="60"/>
      <Unknown index="61"/>
      <Unknown index="62"/>
      <Unknown index="63"/>
      <Unknown index="78"/>
      <Unknown index="79"/>
      <Unknown index="80"/>
      <Unknown index="81"/>
      <Unknown index="82"/>
      <Unknown index="83"/>
      <Unknown index="84"/>
      <Unknown index="85"/>
      <Unknown index="86"/>
      <Unknown index="87"/>
      <Unknown index="88"/>
      <Unknown index="89"/>
      <Unknown index="90"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
