<?xml version="1.0" encoding="UTF-8" standalone="yes"?>
<!-- RSI 3.x signal flow for regler serve (KSS 8.2/8.3). ETHERNET1 output 1 (Stop) feeds STOP1
(Mode 4: leave RSI_MOVECORR() when it is not 0); outputs 2-7 (AK.A1..A6) feed AXISCORR1
(absolute axis correction, limited to the width of each axis range; regler_rsi.src narrows
the limits at run time). Open it in RSI Visual to check it against the installed RSI
version before use. -->
<RSIObjects xsi:noNamespaceSchemaLocation="/Roboter/Config/System/Common/Schemes/RSIContext.xsd" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">
  <RSIObject ObjType="ETHERNET" ObjTypeID="64" ObjID="ETHERNET1">
    <Parameters>
      <Parameter Name="ConfigFile" ParamID="1" ParamValue="regler_rsi_ethernet.xml" IsRuntime="false" />
      <Parameter Name="Timeout" ParamID="1" ParamValue="100" />
      <Parameter Name="Flag" ParamID="4" ParamValue="1" />
      <Parameter Name="Precision" ParamID="8" ParamValue="4" />
    </Parameters>
  </RSIObject>
  <RSIObject ObjType="STOP" ObjTypeID="18" ObjID="STOP1">
    <Inputs>
      <Input InIdx="1" OutObjID="ETHERNET1" OutIdx="1" />
    </Inputs>
    <Parameters>
      <Parameter Name="Mode" ParamID="1" ParamValue="4" />
      <Parameter Name="Channel" ParamID="2" ParamValue="0" />
    </Parameters>
  </RSIObject>
  <RSIObject ObjType="AXISCORR" ObjTypeID="33" ObjID="AXISCORR1">
    <Inputs>
      <Input InIdx="1" OutObjID="ETHERNET1" OutIdx="2" />
      <Input InIdx="2" OutObjID="ETHERNET1" OutIdx="3" />
      <Input InIdx="3" OutObjID="ETHERNET1" OutIdx="4" />
      <Input InIdx="4" OutObjID="ETHERNET1" OutIdx="5" />
      <Input InIdx="5" OutObjID="ETHERNET1" OutIdx="6" />
      <Input InIdx="6" OutObjID="ETHERNET1" OutIdx="7" />
    </Inputs>
    <Parameters>
      <Parameter Name="LowerLimA1" ParamID="1" ParamValue="-266" IsPublic="true" />
      <Parameter Name="LowerLimA2" ParamID="2" ParamValue="-86" IsPublic="true" />
      <Parameter Name="LowerLimA3" ParamID="3" ParamValue="-108" IsPublic="true" />
      <Parameter Name="LowerLimA4" ParamID="4" ParamValue="-700" IsPublic="true" />
      <Parameter Name="LowerLimA5" ParamID="5" ParamValue="-116" IsPublic="true" />
      <Parameter Name="LowerLimA6" ParamID="6" ParamValue="-700" IsPublic="true" />
      <Parameter Name="UpperLimA1" ParamID="13" ParamValue="266" IsPublic="true" />
      <Parameter Name="UpperLimA2" ParamID="14" ParamValue="86" IsPublic="true" />
      <Parameter Name="UpperLimA3" ParamID="15" ParamValue="108" IsPublic="true" />
      <Parameter Name="UpperLimA4" ParamID="16" ParamValue="700" IsPublic="true" />
      <Parameter Name="UpperLimA5" ParamID="17" ParamValue="116" IsPublic="true" />
      <Parameter Name="UpperLimA6" ParamID="18" ParamValue="700" IsPublic="true" />
    </Parameters>
  </RSIObject>
  <RSIObject ObjType="AXISCORRMON" ObjTypeID="82" ObjID="AXISCORRMON1">
    <Parameters>
      <Parameter Name="MaxA1" ParamID="1" ParamValue="266" />
      <Parameter Name="MaxA2" ParamID="2" ParamValue="86" />
      <Parameter Name="MaxA3" ParamID="3" ParamValue="108" />
      <Parameter Name="MaxA4" ParamID="4" ParamValue="700" />
      <Parameter Name="MaxA5" ParamID="5" ParamValue="116" />
      <Parameter Name="MaxA6" ParamID="6" ParamValue="700" />
      <Parameter Name="MaxE1" ParamID="7" ParamValue="6" />
      <Parameter Name="MaxE2" ParamID="8" ParamValue="6" />
      <Parameter Name="MaxE3" ParamID="9" ParamValue="6" />
      <Parameter Name="MaxE4" ParamID="10" ParamValue="6" />
      <Parameter Name="MaxE5" ParamID="11" ParamValue="6" />
      <Parameter Name="MaxE6" ParamID="12" ParamValue="6" />
    </Parameters>
  </RSIObject>
</RSIObjects>
